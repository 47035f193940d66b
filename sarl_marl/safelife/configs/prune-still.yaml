# Prune: remove the red life attached to green still lifes without destroying green.
min_performance: 0.5
partitioning: {min_regions: 2, max_regions: 3}
later_regions: prune medium
