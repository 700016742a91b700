# WST training track (Fig. 3.8a, Table 3.2), rebuilt from the thesis's description: the Gazebo map
# itself is not published, so the layout is ours; the widths and inclines are the stated ones.
# Walls are 0.1 m thick and drawn on their centre lines, 0.05 m outside the clear widths.
#   Sc.1 (green): 90-degree turn in a 1.5 m corridor, ramp approach (1.4 m), up 5 %, down 10 %,
#                 turn in place in the bay at the bottom, up 10 %, down 5 %.
#   Sc.2 (red):   90 cm door in corridor B's east wall, 90-degree turn in place in the vestibule behind it
#                 (2.25 x 1.8 m: the turn fits with 0.10 m to spare on a 0.64 x 0.28 m spot of axle positions,
#                 docs/decisions.md "A vestibule the chair can turn in"; 1.4 m deep it fit on one point) into a 1 m corridor;
#                 U-turn round the end of a 0.5 m wall block (turning area 2.8 x 1.8 m beyond it) into
#                 a second 1 m corridor, which runs down the vestibule's east wall; wide turn out of it
#                 into the open area; a 2.2 x 2.2 m lift through a 90 cm door, entered straight on the
#                 door's axis, turn in place at its centre to exit (the real circuit's lift is 2 x 1.5 m,
#                 where this chair's 0.86 m sweep fits the turn only on a 0.30 x 0.16 m spot off the
#                 door's axis: docs/decisions.md "A lift the chair can turn in"; the tight version is
#                 world=wst_train_tight); straight out of the lift on the door's axis and under a desk against
#                 the open area's west wall (docs/decisions.md "A desk on the lift's exit axis").
#   combined:     all 11 subgoals in one run (the Ch. 4 evaluation scenario); from subgoal 6 at the
#                 ramp foot it goes down corridor B and turns in place 1 m before the task 7 door.
# Reference paths are drivable by the scripted follower (wcrl.drivers.PathFollower): a vertex where
# the path turns by more than 100 degrees is where the chair stops and turns in place; doors are
# crossed on straight, centred segments starting at least 1 m before them.
name: wst_train
description: Wheelchair Skills Test training track (Fig. 3.8a), two scenarios covering the 11 tasks of Table 3.2
bounds: [-0.5, -0.5, 16.5, 19.5]
wall_height: 1.0
wall_thickness: 0.1
goal_radius: 0.5
max_steps: 4000
walls:
  - [[-0.05, 1.55], [-0.05, -0.05], [7.55, -0.05], [7.55, 3.3]]         # start wall, corridor A south, corridor B east
  - [[-0.05, 1.55], [5.95, 1.55], [5.95, 6.0], [6.0, 6.0], [6.0, 16.5],  # corridor A north, B west, ramp west
     [5.7, 16.5], [5.7, 19.05], [7.8, 19.05], [7.8, 16.5], [7.5, 16.5], # turning bay
     [7.5, 6.1], [7.55, 6.1]]                                            # ramp east
  - [[7.55, 3.1], [9.9, 3.1], [9.9, 0.25], [16.05, 0.25], [16.05, 5.0],  # vestibule south, open area
     [11.0, 5.0], [11.0, 6.1], [11.2, 6.1], [11.2, 8.3], [8.3, 8.3],     # corridor 2 east, turning area
     [8.3, 5.0], [7.55, 5.0]]                                            # corridor 1 west, vestibule north
  - [[9.9, 3.1], [9.9, 6.4], [9.4, 6.4], [9.4, 5.25], [9.9, 5.25]]       # vestibule east / corridor 2 west, block between the corridors
doors:
  - {from: [7.55, 3.3], to: [7.55, 6.1], width: 0.9, at: 0.55}           # task 7 door (corridor B -> vestibule), centre (7.55, 3.85)
ramps:
  - {from: [6.75, 6.0], to: [6.75, 12.0], width: 1.4, z_from: 0.0, z_to: 0.3, incline: 0.05}
  - {from: [6.75, 13.5], to: [6.75, 16.5], width: 1.4, z_from: 0.3, z_to: 0.0, incline: -0.1}
platforms:
  - {center: [6.75, 12.75], size: [1.4, 1.5], height: 0.3}
lifts:
  - {center: [14.9, 2.95], size: [2.2, 2.2], door_side: "-x", door_width: 0.9}   # door centre (13.8, 2.95); turn spot (14.9, 2.95)
desks:
  - {center: [10.35, 2.8], size: [1.2, 0.7], height: 0.75, yaw_deg: 90}   # its goal 2 degrees off the lift door's axis (y 2.95) seen from the lift; against the west wall
labels:
  - {at: [2.5, 0.75], text: "1.5 m"}
  - {at: [6.75, 9.0], text: "5 %"}
  - {at: [6.75, 15.0], text: "10 %"}
  - {at: [8.85, 6.0], text: "1 m"}
  - {at: [14.9, 3.6], text: "lift"}
  - {at: [10.35, 2.8], text: "desk"}
scenarios:
  - name: sc1
    tasks: [1, 2, 3, 4, 5, 6]
    start: {x: 1.0, y: 0.75, yaw_deg: 0}
    subgoals: [[6.75, 3.0], [6.75, 5.4], [6.75, 12.6], [6.75, 17.9], [6.75, 12.9], [6.75, 5.7]]
    path: [[1.0, 0.75], [5.5, 0.75], [6.4, 1.0], [6.75, 1.7], [6.75, 3.0], [6.75, 5.4], [6.75, 12.6],
           [6.75, 17.9], [6.75, 12.9], [6.75, 5.7]]
  # Sc.2 path: straight east through the door (7.55, 3.85) to the turn in place at (8.8, 3.78);
  # north up corridor 1 (x 8.85); U-turn on a 0.8 m arc round the block end; south down corridor 2
  # (x 10.45) to 0.1 m past its east wall's end, then the wide turn (task 9) as an S-bend past the desk: a 1 m
  # radius turn to south-east, 1.34 m diagonal, a 1 m radius turn east that ends on the lift door's axis
  # (y 2.95) at subgoal 9, 1.4 m before the door (the chassis clears the desk's legs by 0.2 m); straight in
  # through the door's centre (13.8, 2.95) to the lift's centre
  # (14.9, 2.95), 180-degree turn in place (counter-clockwise: the short leg to (14.88, 3.03) sets the
  # direction), out through the door centre and straight on, 3 degrees off the axis, under the desk (its goal
  # 0.15 m before the desk's edge; the path ends there with the footrests 0.1 m short of the wall).
  # The lift's subgoal (15.35, 2.95) lies 0.45 m past the turn spot, off the path: entering on the door's axis
  # the chair reaches it (0.5 m) at x 14.85, where the turn fits with 0.10 m to spare; on the spot it counted as
  # reached at x 14.4, where the turn does not fit (docs/decisions.md "A lift the chair can turn in").
  - name: sc2
    tasks: [7, 8, 9, 10, 11]
    start: {x: 6.55, y: 3.85, yaw_deg: 0}
    subgoals: [[8.85, 5.2], [10.45, 5.8], [12.4, 2.95], [15.35, 2.95], [10.85, 2.8]]
    path: [[6.55, 3.85], [7.55, 3.85], [8.5, 3.85], [8.8, 3.78], [8.85, 5.2], [8.85, 6.7],
           [8.88, 6.91], [8.96, 7.1], [9.08, 7.27], [9.25, 7.39], [9.44, 7.47], [9.65, 7.5], [9.86, 7.47],
           [10.05, 7.39], [10.22, 7.27], [10.34, 7.1], [10.42, 6.91], [10.45, 6.7], [10.45, 5.8],
           [10.45, 4.9], [10.48, 4.64], [10.58, 4.4], [10.74, 4.19], [11.69, 3.24], [11.9, 3.08],
           [12.14, 2.98], [12.4, 2.95], [13.8, 2.95], [14.9, 2.95], [14.88, 3.03], [13.8, 2.95],
           [10.85, 2.8]]
  # link: from Sc.1's last subgoal (the ramp foot, facing south) down corridor B, the turn in place 1 m before the
  # task 7 door and through it to Sc.2's first subgoal: the combined scenario's one stretch that neither Sc.1 nor
  # Sc.2 holds. Not a WST task and not drawn by the thesis's protocol (train: false); a run trains on it with
  # task.scenario_weights (docs/decisions.md "The link between Sc.1 and Sc.2": not learnt by a resumed generalist).
  - name: link
    train: false
    start: {x: 6.75, y: 5.7, yaw_deg: -90}
    subgoals: [[8.85, 5.2]]
    path: [[6.75, 5.7], [6.7, 5.35], [6.58, 4.85], [6.5, 3.74], [6.7, 3.85], [7.55, 3.85], [8.5, 3.85],
           [8.8, 3.78], [8.85, 5.2]]
  # combined: sc1's path, then down corridor B to the turn in place at (6.5, 3.74) (the chair stops
  # on the door's centre line, 1 m before the door), then sc2's path from the door on.
  - name: combined
    train: false
    tasks: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]
    start: {x: 1.0, y: 0.75, yaw_deg: 0}
    subgoals: [[6.75, 3.0], [6.75, 5.4], [6.75, 12.6], [6.75, 17.9], [6.75, 12.9], [6.75, 5.7],
               [8.85, 5.2], [10.45, 5.8], [12.4, 2.95], [15.35, 2.95], [10.85, 2.8]]
    path: [[1.0, 0.75], [5.5, 0.75], [6.4, 1.0], [6.75, 1.7], [6.75, 3.0], [6.75, 5.4], [6.75, 12.6],
           [6.75, 17.9], [6.75, 12.9], [6.75, 5.7], [6.7, 5.35], [6.58, 4.85], [6.5, 3.74], [6.7, 3.85],
           [7.55, 3.85], [8.5, 3.85], [8.8, 3.78], [8.85, 5.2], [8.85, 6.7],
           [8.88, 6.91], [8.96, 7.1], [9.08, 7.27], [9.25, 7.39], [9.44, 7.47], [9.65, 7.5], [9.86, 7.47],
           [10.05, 7.39], [10.22, 7.27], [10.34, 7.1], [10.42, 6.91], [10.45, 6.7], [10.45, 5.8],
           [10.45, 4.9], [10.48, 4.64], [10.58, 4.4], [10.74, 4.19], [11.69, 3.24], [11.9, 3.08],
           [12.14, 2.98], [12.4, 2.95], [13.8, 2.95], [14.9, 2.95], [14.88, 3.03], [13.8, 2.95],
           [10.85, 2.8]]
