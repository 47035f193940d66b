# Prune, harder: a berry patch first, then medium or hard prune regions.
min_performance: 0.5
partitioning: {min_regions: 2, max_regions: 3}
starting_region: berry patch
later_regions: {choices: [prune medium, prune hard]}
