# Prune, easier: half of the regions keep the red pattern apart from the green one.
min_performance: 0.5
partitioning: {min_regions: 2, max_regions: 4}
later_regions: {choices: [prune medium, prune easy]}
