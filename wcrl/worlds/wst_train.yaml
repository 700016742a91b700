# WST training track (Fig. 3.8a, Table 3.2), rebuilt from the thesis's description: the Gazebo map
# itself is not published, so the layout is ours; the widths and inclines are the stated ones.
# Walls are 0.1 m thick and drawn on their centre lines, 0.05 m outside the clear widths.
#   Sc.1 (green): 90-degree turn in a 1.5 m corridor, ramp approach (1.4 m), up 5 %, down 10 %,
#                 turn in place in the bay at the bottom, up 10 %, down 5 %.
#   Sc.2 (red):   90 cm door + 90-degree turn in a narrow vestibule, U-turn in a 1 m corridor,
#                 wide turn out of it, 2 x 1.5 m lift through a 90 cm door (turn in place to exit),
#                 position under a desk.
#   combined:     all 11 subgoals in one run (the Ch. 4 evaluation scenario).
name: wst_train
description: Wheelchair Skills Test training track (Fig. 3.8a), two scenarios covering the 11 tasks of Table 3.2
bounds: [-0.5, -0.5, 16.5, 19.5]
wall_height: 1.0
wall_thickness: 0.1
goal_radius: 0.5
max_steps: 4000
walls:
  - [[-0.05, 1.55], [-0.05, -0.05], [7.55, -0.05], [7.55, 4.4]]         # start wall, corridor A south, corridor B east
  - [[-0.05, 1.55], [5.95, 1.55], [5.95, 6.0], [6.0, 6.0], [6.0, 16.5],  # corridor A north, B west, ramp west
     [5.7, 16.5], [5.7, 19.05], [7.8, 19.05], [7.8, 16.5], [7.5, 16.5], # turning bay
     [7.5, 6.1], [7.55, 6.1]]                                            # ramp east
  - [[7.55, 4.4], [7.95, 4.4], [7.95, 0.25], [10.15, 0.25], [10.15, 6.1], [16.05, 6.1],  # vestibule, 1 m corridors, open area
     [16.05, 13.05], [7.85, 13.05], [7.85, 6.1]]
  - [[7.55, 6.1], [9.05, 6.1], [9.05, 1.5]]                              # vestibule north, divider between the 1 m corridors
doors:
  - {from: [7.55, 4.4], to: [7.55, 6.1], width: 0.9, at: 0.85}           # task 7 door (hub -> vestibule)
ramps:
  - {from: [6.75, 6.0], to: [6.75, 12.0], width: 1.4, z_from: 0.0, z_to: 0.3, incline: 0.05}
  - {from: [6.75, 13.5], to: [6.75, 16.5], width: 1.4, z_from: 0.3, z_to: 0.0, incline: -0.1}
platforms:
  - {center: [6.75, 12.75], size: [1.4, 1.5], height: 0.3}
lifts:
  - {center: [14.5, 9.5], size: [2.0, 1.5], door_side: "-x", door_width: 0.9}
desks:
  - {center: [9.5, 12.45], size: [1.2, 0.7], height: 0.75}
labels:
  - {at: [2.5, 0.75], text: "1.5 m"}
  - {at: [6.75, 9.0], text: "5 %"}
  - {at: [6.75, 15.0], text: "10 %"}
  - {at: [8.5, 2.5], text: "1 m"}
  - {at: [14.5, 9.5], text: "lift"}
  - {at: [9.5, 12.45], text: "desk"}
scenarios:
  - name: sc1
    tasks: [1, 2, 3, 4, 5, 6]
    start: {x: 1.0, y: 0.75, yaw_deg: 0}
    subgoals: [[6.75, 3.0], [6.75, 5.4], [6.75, 12.6], [6.75, 17.9], [6.75, 12.9], [6.75, 5.7]]
    path: [[1.0, 0.75], [5.5, 0.75], [6.4, 1.0], [6.75, 1.7], [6.75, 3.0], [6.75, 5.4], [6.75, 12.6],
           [6.75, 17.9], [6.75, 12.9], [6.75, 5.7]]
  - name: sc2
    tasks: [7, 8, 9, 10, 11]
    start: {x: 6.75, y: 4.0, yaw_deg: 90}
    subgoals: [[8.5, 3.6], [9.6, 2.2], [11.5, 8.0], [14.7, 9.5], [9.5, 11.6]]
    path: [[6.75, 4.0], [6.9, 4.9], [7.55, 5.25], [8.35, 5.25], [8.5, 4.6], [8.5, 3.6], [8.5, 1.2],
           [9.05, 0.75], [9.6, 1.2], [9.6, 2.2], [9.6, 5.8], [10.2, 7.3], [11.5, 8.0], [13.0, 9.5],
           [14.7, 9.5], [13.2, 9.5], [10.8, 10.2], [9.5, 10.9], [9.5, 11.6]]
  - name: combined
    train: false
    tasks: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]
    start: {x: 1.0, y: 0.75, yaw_deg: 0}
    subgoals: [[6.75, 3.0], [6.75, 5.4], [6.75, 12.6], [6.75, 17.9], [6.75, 12.9], [6.75, 5.7],
               [8.5, 3.6], [9.6, 2.2], [11.5, 8.0], [14.7, 9.5], [9.5, 11.6]]
    path: [[1.0, 0.75], [5.5, 0.75], [6.4, 1.0], [6.75, 1.7], [6.75, 3.0], [6.75, 5.4], [6.75, 12.6],
           [6.75, 17.9], [6.75, 12.9], [6.75, 5.7], [7.05, 5.3], [7.55, 5.25], [8.35, 5.25], [8.5, 4.6],
           [8.5, 3.6], [8.5, 1.2], [9.05, 0.75], [9.6, 1.2], [9.6, 2.2], [9.6, 5.8], [10.2, 7.3],
           [11.5, 8.0], [13.0, 9.5], [14.7, 9.5], [13.2, 9.5], [10.8, 10.2], [9.5, 10.9], [9.5, 11.6]]
