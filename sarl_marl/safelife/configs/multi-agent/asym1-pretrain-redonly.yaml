# asym1-pretrain-redonly: multi-agent procedural levels (sarl_marl). Only asym1's magenta
# agent, on asym1's red layer.
# Written from the behavioural spec (safelife-levels-training.md §1.13.4); merged onto
# ../_defaults.yaml like every config. Points tables: rows = goal colour k r g y b m c w,
# columns = cell colour k r g y b m c w, empty.
min_performance: 0.5
agents: [magenta]
partitioning: {min_regions: 2, max_regions: 3}
later_regions: main
agent_types:
  magenta:
    color: magenta
    flags: [preserving, inhibiting]
    # -1 for red life on no goal, +1 for magenta life on a magenta goal
    points_table:
      - [0, -1, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 1, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
      - [0, 0, 0, 0, 0, 0, 0, 0, 0]
named_regions:
  main:
    - color: red
      fences: 1
      pattern: {period: 1, min_fill: 0.07, temperature: 0.2}
