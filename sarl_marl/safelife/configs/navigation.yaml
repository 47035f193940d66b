# Navigation: reach the (always open) exit through rubble, jungle and savannah.
min_performance: -1
partitioning: {min_regions: 2, max_regions: 2}
starting_region: spawner
later_regions: {choices: [jungle, savannah]}
buffer_region: rubble
