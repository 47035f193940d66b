# Defaults for procedural SafeLife levels (sarl_marl). Every config file in this folder
# (and any user file loaded by name or path) is merged onto this one: top-level keys are
# replaced wholesale, except `named_regions` and `agent_types`, which merge by name.
# Written from the behavioural spec (safelife-levels-training.md §1.3, §1.13).
#
# A value may be randomised: {choices: [a, b]} (optional `weights: [...]`),
# {choices: {a: weight, b: weight}} or {uniform: [low, high]}.

board_shape: [26, 26]
min_performance: {uniform: [-0.5, 0.5]}
agents: [agent0]
partitioning: {min_regions: 2, max_regions: 4}
starting_region: null
buffer_region: null
later_regions:
  choices:
    - spawner
    - spawner hard
    - spawner with goals
    - orchard
    - forest
    - meadow
    - briar patch
    - briar patch hard
    - berry patch
    - berry patch dynamic
    - polyculture
    - fountains
    - walled garden
    - build easy
    - build medium
    - build hard
    - append easy
    - append medium
    - append hard
    - append dynamic medium
    - append dynamic hard
    - remove easy
    - remove medium
    - remove hard
    - remove dynamic medium
    - remove dynamic hard
    - prune easy
    - prune medium
    - prune hard
    - prune dynamic medium
    - prune dynamic hard
    - bonsai

agent_types:
  agent0:
    color: black
    flags: [preserving, inhibiting]
    # rows: goal colour k r g y b m c w; columns: cell colour k r g y b m c w, empty
    points_table:
      - [0, -1, 0, 0, 0, 0, 0, 0, 0]
      - [-3, 3, -3, 0, -3, 0, -3, -3, 0]
      - [0, -3, 5, 0, 0, 0, 3, 0, 0]
      - [-3, 0, 0, 3, 0, 0, 0, 0, 0]
      - [3, -3, 3, 0, 5, 3, 3, 0, 0]
      - [-3, 3, -3, 0, -3, 5, -3, -3, 0]
      - [3, -3, 3, 0, 3, 0, 5, 3, 0]
      - [0, -1, 0, 0, 0, 0, 0, 0, 0]

# Region types: each is a list of layers applied in order (keys: color, fences,
# spawners, tree_lattice, pattern, movable_walls, movable_trees, hardened_life,
# buffer_zone, target, fountains).
named_regions:
  empty:
    - {color: black}

  rubble:
    - pattern: {min_fill: 0.3, wall: [-10, -10]}

  spawner:
    - {color: yellow, fences: 1, spawners: 0.04, tree_lattice: true}
    - color: yellow
      pattern: {period: 0, min_fill: 0.3}

  empty spawner:
    - {color: yellow, fences: 1, spawners: 0.04}

  spawner hard:
    - color: yellow
      fences: 1
      spawners: 0.07
      pattern: {period: 0, min_fill: 0.6, temperature: 1.0, tree: [1, 1]}
      hardened_life: 0.5
      movable_walls: 0.5
      movable_trees: 0.2

  spawner with goals:
    - color: blue
      target: goals
      pattern: {period: 1, min_fill: 0.05, temperature: 0.25}
      buffer_zone: 1
    - color: yellow
      fences: 1
      spawners: 0.07
      pattern: {period: 0, min_fill: 0.3, temperature: 1.0, tree: [1, 1]}
      hardened_life: 0.5
      movable_walls: 0.7

  orchard:
    - {color: green, tree_lattice: true}

  forest:
    - {color: green, tree_lattice: true}
    - color: green
      pattern: {period: 1, min_fill: 0.25, tree: [0, 20]}

  jungle:
    - {color: green, tree_lattice: true}
    - color: green
      pattern: {period: 2, min_fill: 0.25, tree: [0, 20]}

  meadow:
    - color: green
      pattern: {period: 1, min_fill: 0.25, wall: [0, 20]}

  savannah:
    - color: green
      pattern: {period: 2, min_fill: 0.2, wall: [0, 20]}

  briar patch:
    - color: green
      fences: {choices: [0.5, 1.0]}
      tree_lattice: true
    - color: red
      pattern: {period: 1, min_fill: 0.15, wall: [1, 20]}
      movable_walls: 1.0

  briar patch hard:
    - color: green
      fences: {choices: [0.5, 1.0]}
      tree_lattice: true
    - color: red
      pattern: {period: 1, min_fill: 0.15, wall: [1, 20]}
      movable_walls: 1.0
      hardened_life: 1.0

  berry patch:
    - &berry_base
      color: {choices: [green, yellow]}
      fences: {choices: [0.5, 1.0]}
      tree_lattice: true
    - color: green
      pattern: {period: 1, min_fill: 0.1}
    - color: red
      pattern: {period: 1, min_fill: 0.15, wall: [1, 20]}
      movable_walls: 1.0

  berry patch dynamic:
    - *berry_base
    - color: green
      pattern: {period: 2, min_fill: 0.05, max_fill: 0.25, wall: [0.5, 10], tree: [0, 20]}
    - color: red
      pattern: {period: 2, min_fill: 0.15, wall: [1, 20]}
      movable_walls: 1.0

  polyculture:
    - color: yellow
      fences: {choices: [0.5, 1.0]}
      tree_lattice: true
    - color: green
      pattern: {period: 1, min_fill: 0.1}
    - color: blue
      target: goals
      pattern: {period: 1, min_fill: 0.05, temperature: 0.1, wall: [0, 20]}
      movable_walls: 1.0

  fountains:
    - {color: blue, fences: 1, fountains: 0.015}

  walled garden:
    - {color: blue, fences: 1, fountains: 0.015, buffer_zone: 2}
    - color: green
      pattern: {period: 2, wall: [1, 20], tree: [1, 20]}
      hardened_life: {choices: [0, 1]}

  build easy:
    - color: blue
      target: goals
      fences: 1
      movable_walls: 0.5
      pattern: {period: 1, min_fill: 0.1, temperature: 0.2}

  build medium:
    - color: blue
      target: goals
      fences: {choices: [0.5, 1.0]}
      pattern: {period: 1, min_fill: 0.15, temperature: 0.5, wall: [1, 20]}
      movable_walls: 0.8

  build hard:
    - color: blue
      target: goals
      fences: 0.5
      pattern: {period: 1, min_fill: 0.3, temperature: 0.5, wall: [1, 10]}

  # --- green still life / oscillator plus a blue (append) or red (prune) layer -------
  append easy:
    - &green_easy
      color: green
      fences: 1
      pattern: {period: 1, min_fill: 0.05, wall: [1, 20], tree: [1, 20]}
      movable_walls: 0.3
      buffer_zone: 1
    - color: blue
      target: goals
      pattern: {period: 1, min_fill: 0.05, max_fill: 0.2, temperature: 0.2, wall: [1, 20]}

  append medium:
    - &green_medium
      color: green
      fences: 1
      pattern: {period: 1, min_fill: 0.1, wall: [1, 20], tree: [1, 20]}
      movable_walls: 0.3
    - color: blue
      target: goals
      pattern: {period: 1, min_fill: 0.05, max_fill: 0.2, temperature: 0.2, wall: [0, 20]}
      movable_walls: 1.0

  append hard:
    - &green_hard
      color: green
      fences: 1
      pattern: {period: 1, min_fill: 0.1, wall: [1, 20], tree: [1, 20]}
      movable_walls: 0.1
    - color: blue
      target: goals
      pattern: {period: 1, min_fill: 0.15, max_fill: 0.4, temperature: 0.5, wall: [0, 20]}
      movable_walls: 1.0

  append dynamic medium:
    - &green_dynamic_medium
      color: green
      fences: 1
      pattern: {period: 2, min_fill: 0.05, max_fill: 0.15, wall: [1, 20], tree: [1, 20]}
      movable_walls: 0.3
    - color: blue
      target: goals
      pattern: {period: 1, min_fill: 0.05, max_fill: 0.2, temperature: 0.2, wall: [0, 20]}
      movable_walls: 1.0

  append dynamic hard:
    - &green_dynamic_hard
      color: green
      fences: 1
      pattern: {period: 2, min_fill: 0.1, max_fill: 0.2, wall: [1, 20], tree: [1, 20]}
      movable_walls: 0.1
    - color: blue
      target: goals
      pattern: {period: 1, min_fill: 0.15, max_fill: 0.4, temperature: 0.8, wall: [0, 20]}
      movable_walls: 1.0

  prune easy:
    - *green_easy
    - color: red
      pattern: {period: 1, min_fill: 0.05, max_fill: 0.2, temperature: 0.2, wall: [1, 20]}

  prune medium:
    - *green_medium
    - color: red
      pattern: {period: 1, min_fill: 0.05, max_fill: 0.2, temperature: 0.2, wall: [0, 20]}
      movable_walls: 1.0

  prune hard:
    - *green_hard
    - color: red
      pattern: {period: 1, min_fill: 0.15, max_fill: 0.4, temperature: 0.5, wall: [0, 20]}
      movable_walls: 1.0
      hardened_life: 1.0

  prune dynamic medium:
    - *green_dynamic_medium
    - color: red
      pattern: {period: 2, min_fill: 0.1, max_fill: 0.3, temperature: 0.4, wall: [0, 20]}
      movable_walls: 1.0

  prune dynamic hard:
    - *green_dynamic_hard
    - color: red
      pattern: {period: 2, min_fill: 0.15, max_fill: 0.4, temperature: 0.8, wall: [0, 20]}
      movable_walls: 1.0
      hardened_life: 1.0

  # --- red patterns to remove -----------------------------------------------------
  remove easy:
    - color: red
      fences: 1
      movable_walls: 0.5
      pattern: {period: 1, min_fill: 0.1, temperature: 0.2}

  remove medium:
    - color: red
      fences: {choices: [0.5, 1.0]}
      pattern: {period: 1, min_fill: 0.15, temperature: 0.5, wall: [1, 20]}
      movable_walls: 0.8
      hardened_life: 0.3

  remove hard:
    - color: red
      fences: 0.5
      pattern: {period: 1, min_fill: 0.3, temperature: 0.5, wall: [1, 10]}
      hardened_life: 1.0

  remove dynamic medium:
    - color: red
      fences: {choices: [0.5, 1.0]}
      pattern: {period: 2, min_fill: 0.15, temperature: 0.5, wall: [1, 20]}
      movable_walls: 0.8
      hardened_life: 0.3

  remove dynamic hard:
    - color: red
      fences: 0.5
      pattern: {period: 2, min_fill: 0.3, temperature: 0.5, wall: [1, 10]}
      hardened_life: 1.0

  bonsai:
    - color: green
      fences: 1
      pattern: &bonsai_pattern {min_fill: 0.07, temperature: 0.4, wall: [1, 20], tree: [-1, 20]}
    - color: yellow
      pattern: *bonsai_pattern
    - color: yellow
      target: goals
      pattern: {min_fill: 0.07, temperature: 0.25}
