# Append: fill the blue goal cells with life so that the union with green stays still.
min_performance: 0.5
partitioning: {min_regions: 2, max_regions: 3}
starting_region: append medium
later_regions: append medium
