# build-coop: multi-agent procedural levels (sarl_marl). Two black agents with the
# game's built-in points table build the same blue goal patterns together.
# Written from the behavioural spec (safelife-levels-training.md §1.13.4); merged onto
# ../_defaults.yaml like every config. Points tables: rows = goal colour k r g y b m c w,
# columns = cell colour k r g y b m c w, empty.
min_performance: 0.5
agents: [default, default]
partitioning: {min_regions: 2, max_regions: 3}
later_regions: build easy
