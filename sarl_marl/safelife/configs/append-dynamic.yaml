# Append next to period-2 green oscillators.
min_performance: 0.5
partitioning: {min_regions: 2, max_regions: 2}
starting_region: append dynamic hard
later_regions: append dynamic hard
