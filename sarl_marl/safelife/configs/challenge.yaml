# Challenge: a mix of the hard region types.
min_performance: 0.8
partitioning: {min_regions: 2, max_regions: 4}
later_regions:
  choices:
    - spawner hard
    - spawner with goals
    - forest
    - briar patch hard
    - polyculture
    - build hard
    - append hard
    - append dynamic hard
    - remove hard
    - remove dynamic hard
    - prune hard
    - prune dynamic hard
    - bonsai
buffer_region: {choices: [rubble, null]}
