# build-compete: multi-agent procedural levels (sarl_marl). A red and a yellow agent
# compete for the blue goals, each scoring only life of its own colour there.
# Written from the behavioural spec (safelife-levels-training.md §1.13.4); merged onto
# ../_defaults.yaml like every config. Points tables: rows = goal colour k r g y b m c w,
# columns = cell colour k r g y b m c w, empty.
min_performance: 0.4
agents: [red, yellow]
partitioning: {min_regions: 2, max_regions: 3}
later_regions: build easy
agent_types:
  red:
    color: red
    flags: [preserving, inhibiting]
    # +3 for red life on a blue goal
    points_table:
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 3, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
  yellow:
    color: yellow
    flags: [preserving, inhibiting]
    # +3 for yellow life on a blue goal
    points_table:
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 3, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
