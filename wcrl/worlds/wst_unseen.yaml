# Unseen evaluation environment (Fig. 3.8b, Sec. 3.5.2): used only for evaluation, never trained on.
# The thesis shows the Gazebo map only as a picture ("less linear, more open-spaced, slightly less
# complex manoeuvres" than Fig. 3.8a); this layout is ours, built to that description:
#   - an open plaza/atrium (with two pillars, a bench and a planter) instead of a linear track,
#   - 2 m corridors (the ramp corridor S, the north-east corridor NE and the hall H),
#   - two rooms (A and B) with 1.0 m doors (D1-D4), so the paths form one big loop,
#   - one gentle ramp: up 5 % to a 1.5 m landing (platform) and down 5 % again, as wide as S.
# Walls are 0.1 m thick and drawn on their centre lines, 0.05 m outside the clear widths.
# Chair: 1.10 x 0.64 m, axle 0.30 m from the rear; every reference path below was checked with
# scripts/render_worlds.py --check-paths (the chair placed every 0.1 m along it touches nothing).
#   path1 (blue):   plaza -> S -> up the ramp -> landing -> down -> 90-degree turn -> NE -> D4 -> room B
#   path2 (orange): room B -> D3 -> hall H -> D2 -> room A -> D1 -> plaza -> atrium
name: wst_unseen
description: Unseen evaluation environment (Fig. 3.8b), more open than the training track, two paths
bounds: [-0.5, -0.5, 19.5, 14.5]
wall_height: 1.0
wall_thickness: 0.1
goal_radius: 0.5
max_steps: 2500
walls:
  - [[-0.05, -0.05], [19.05, -0.05], [19.05, 14.05], [-0.05, 14.05], [-0.05, -0.05]]  # outer
  - [[8.0, 2.05], [16.95, 2.05], [16.95, 9.05]]   # S north wall, NE west wall
  - [[6.05, 11.95], [10.95, 11.95]]                # hall H south wall
doors:
  - {from: [-0.05, 6.05], to: [6.05, 6.05], width: 1.0, at: 3.05}    # D1: room A south, x = 3.0
  - {from: [6.05, 6.05], to: [6.05, 14.05], width: 1.0, at: 6.95}    # D2: room A east, y = 13.0
  - {from: [10.95, 9.05], to: [10.95, 14.05], width: 1.0, at: 3.95}  # D3: room B west, y = 13.0
  - {from: [10.95, 9.05], to: [19.05, 9.05], width: 1.0, at: 7.05}   # D4: room B south, x = 18.0
ramps:
  - {from: [9.0, 1.0], to: [12.0, 1.0], width: 2.0, z_from: 0.0, z_to: 0.15, incline: 0.05}
  - {from: [13.5, 1.0], to: [16.5, 1.0], width: 2.0, z_from: 0.15, z_to: 0.0, incline: -0.05}
platforms:
  - {center: [12.75, 1.0], size: [1.5, 2.0], height: 0.15}
boxes:
  - {center: [0.6, 4.0], size: [0.5, 1.4, 0.45]}   # bench against the west wall
  - {center: [9.5, 7.0], size: [1.0, 1.0, 0.8]}    # planter in the atrium
cylinders:
  - {center: [6.8, 9.0], radius: 0.3}              # pillars
  - {center: [13.5, 6.8], radius: 0.3}
labels:
  - {at: [3.0, 10.0], text: "room A"}
  - {at: [15.0, 12.8], text: "room B"}
  - {at: [8.5, 12.4], text: "hall H (2 m)"}
  - {at: [8.3, 1.6], text: "S (2 m)"}
  - {at: [18.0, 7.0], text: "NE (2 m)"}
  - {at: [11.5, 8.5], text: "atrium"}
  - {at: [5.0, 5.3], text: "plaza"}
scenarios:
  - name: path1
    start: {x: 1.5, y: 1.0, yaw_deg: 0}
    subgoals: [[7.5, 1.0], [12.75, 1.0], [18.0, 4.5], [18.0, 10.5], [14.5, 11.5]]
    path: [[1.5, 1.0], [7.5, 1.0], [12.75, 1.0], [17.0, 1.0], [17.7, 1.3], [18.0, 2.0], [18.0, 4.5],
           [18.0, 10.5], [14.5, 11.5]]
  - name: path2
    start: {x: 13.0, y: 13.0, yaw_deg: 180}
    subgoals: [[9.5, 13.0], [4.5, 13.0], [3.0, 7.5], [3.0, 4.5], [10.0, 3.6], [15.0, 5.0]]
    path: [[13.0, 13.0], [9.5, 13.0], [4.5, 13.0], [3.4, 12.7], [3.0, 11.8], [3.0, 7.5], [3.0, 4.5],
           [4.2, 3.6], [10.0, 3.6], [15.0, 5.0]]
