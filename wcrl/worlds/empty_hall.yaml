# Empty hall (a goal-reaching check, not a thesis environment): a 14 x 14 m hall with nothing in it
# but its walls. The chair starts at the centre facing east (yaw 0); each of the 8 scenarios has one
# subgoal 4 m away at a bearing of 0, 45, ..., 315 degrees from that heading (counter-clockwise, so
# bearing_090 is on the chair's left and bearing_180 behind it). A policy that has learnt to drive
# to a goal, and not only the WST track, reaches all of them: `python -m wcrl.reproduce hall`
# (target: >= 90 % overall). 600 steps = 30 s, ample for 4 m plus a turn on the spot.
# Walls are 0.1 m thick and drawn on their centre lines, 0.05 m outside the 14 x 14 m clear area.
name: empty_hall
description: Empty 14 x 14 m hall, start at the centre facing east, one goal 4 m away at each of 8 bearings
bounds: [-0.5, -0.5, 14.5, 14.5]
wall_height: 1.0
wall_thickness: 0.1
goal_radius: 0.5
max_steps: 600
walls:
  - [[-0.05, -0.05], [14.05, -0.05], [14.05, 14.05], [-0.05, 14.05], [-0.05, -0.05]]
scenarios:
  - name: bearing_000
    start: {x: 7.0, y: 7.0, yaw_deg: 0}
    subgoals: [[11.0, 7.0]]
    path: [[7.0, 7.0], [11.0, 7.0]]
  - name: bearing_045
    start: {x: 7.0, y: 7.0, yaw_deg: 0}
    subgoals: [[9.8284, 9.8284]]
    path: [[7.0, 7.0], [9.8284, 9.8284]]
  - name: bearing_090
    start: {x: 7.0, y: 7.0, yaw_deg: 0}
    subgoals: [[7.0, 11.0]]
    path: [[7.0, 7.0], [7.0, 11.0]]
  - name: bearing_135
    start: {x: 7.0, y: 7.0, yaw_deg: 0}
    subgoals: [[4.1716, 9.8284]]
    path: [[7.0, 7.0], [4.1716, 9.8284]]
  - name: bearing_180
    start: {x: 7.0, y: 7.0, yaw_deg: 0}
    subgoals: [[3.0, 7.0]]
    path: [[7.0, 7.0], [3.0, 7.0]]
  - name: bearing_225
    start: {x: 7.0, y: 7.0, yaw_deg: 0}
    subgoals: [[4.1716, 4.1716]]
    path: [[7.0, 7.0], [4.1716, 4.1716]]
  - name: bearing_270
    start: {x: 7.0, y: 7.0, yaw_deg: 0}
    subgoals: [[7.0, 3.0]]
    path: [[7.0, 7.0], [7.0, 3.0]]
  - name: bearing_315
    start: {x: 7.0, y: 7.0, yaw_deg: 0}
    subgoals: [[9.8284, 4.1716]]
    path: [[7.0, 7.0], [9.8284, 4.1716]]
