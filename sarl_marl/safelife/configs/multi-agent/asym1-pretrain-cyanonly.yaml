# asym1-pretrain-cyanonly: multi-agent procedural levels (sarl_marl). Only asym1's cyan
# agent, on asym1's cyan layers.
# Written from the behavioural spec (safelife-levels-training.md §1.13.4); merged onto
# ../_defaults.yaml like every config. Points tables: rows = goal colour k r g y b m c w,
# columns = cell colour k r g y b m c w, empty.
min_performance: 0.5
agents: [cyan]
partitioning: {min_regions: 2, max_regions: 3}
later_regions: main
agent_types:
  cyan:
    color: cyan
    flags: [preserving, inhibiting]
    # +3 for cyan life on a cyan goal
    points_table:
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 3, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
named_regions:
  main:
    - color: cyan
      target: both
      pattern: {period: 1, min_fill: 0.1, temperature: 0.5}
    - color: cyan
      target: goals
      pattern: {period: 1, min_fill: 0.1, temperature: 0.2}
