# Shared-control training arena (Fig. 4.2, Sec. 4.5.1): a bounded 12 x 12 m area, walled all
# around, with no fixed obstacles. Its obstacles (boxes and cylinders of random size and yaw) are
# procedurally generated: re-spawned at random positions every `respawn_every` episodes, at least
# `boundary_margin` from the walls and `min_gap` apart (a chair-sized passage between any two, by
# their bounding circles), see wcrl/sim/procedural.py. Each episode also draws a random start pose
# and `n_goals` random goals in the free space, `goal_min_distance` apart (wcrl/tasks/navigation.py),
# so the scenario below only provides a start pose (for evaluation resets) and no subgoals.
# With these numbers sample_arena placed all 14 obstacles for each of 200 seeds tried (16 would fail
# for 1 seed in 200, 18 for 23), and the task's start + 3 goals were always found; tests/test_worlds.py
# checks 20 seeds.
# Walls are 0.1 m thick and drawn on their centre lines, 0.05 m outside the 12 x 12 m clear area.
name: arena
description: Shared-control training arena (Fig. 4.2), 12 x 12 m, procedurally re-spawned obstacles and random goals
bounds: [-0.5, -0.5, 12.5, 12.5]
wall_height: 1.0
wall_thickness: 0.1
goal_radius: 0.5
max_steps: 1000
walls:
  - [[-0.05, -0.05], [12.05, -0.05], [12.05, 12.05], [-0.05, 12.05], [-0.05, -0.05]]
procedural:
  area: [0.0, 0.0, 12.0, 12.0]   # the inside of the walls
  n_obstacles: 14
  size_range: [0.3, 1.2]         # box sides / cylinder diameters, m
  min_gap: 1.3                   # between obstacles' bounding circles, m (chair width 0.64 + slack)
  boundary_margin: 0.8           # obstacle-free band along the walls, m
  respawn_every: 20              # episodes
  n_goals: 3
  goal_min_distance: 3.0         # between goals (and from the start), m
  shapes: [box, cylinder]
  height: 1.0
scenarios:
  - name: arena
    start: {x: 6.0, y: 0.45, yaw_deg: 0}   # inside the obstacle-free band along the south wall
    subgoals: []
