# Append, easier: some regions are plain "build" regions with blue goals only.
min_performance: 0.5
partitioning: {min_regions: 2, max_regions: 3}
starting_region: append medium
later_regions: {choices: [append medium, build easy]}
