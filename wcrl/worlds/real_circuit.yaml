# Real-world test circuit (Fig. 4.11, Sec. 4.6.3): the shortened real version of the WST track that
# the participants drove, with and without assistance (and with the head interface, Ch. 5). The
# real building is not published; this layout is ours, built from the description: start = finish,
# a 90-degree turn in a narrow (1.2 m) corridor, a 1 m corridor, static obstacles (boxes) and a
# 2 x 1.5 m "lift" with a 0.9 m door that must be entered, stopped in and turned out of.
#   hall W [0,4] x [0,7]         start/finish, two boxes to drive around on the way back
#   corridor B [4,11.6] x [0,1.2]  1.2 m wide, ends in the 90-degree turn into corridor E
#   corridor E [10.4,11.6] x [1.2,4.2]  1.2 m wide, leads straight into the lobby and the lift
#   lobby L [8.4,11.6] x [4.2,6.65]     where the chair turns from the lift into corridor T
#   lift: interior [10.25,11.75] x [6.75,8.75] (2.0 m deep, 1.5 m wide), 0.9 m door facing south
#   corridor T [4,8.4] x [5,6]     1.0 m wide, back to the hall
# Turning in place inside the lift: rotating about the axle midpoint, the front corners sweep a
# 0.86 m circle on the side the chair turns towards and the rear corners 0.44 m on the other, so
# in a 1.5 m wide car the axle must sit 0.16-0.26 m off the centre line (away from the turn) for a
# 180-degree turn; at the centre the chair has to back and fill. The reference path simply goes to
# the lift centre and back out along the centre line.
# Walls are 0.1 m thick and drawn on their centre lines, 0.05 m outside the clear widths.
name: real_circuit
description: Real-world circuit (Fig. 4.11), start = finish, narrow 90-degree turn, 1 m corridor, obstacles, 2 x 1.5 m lift
bounds: [-0.5, -0.5, 12.5, 9.5]
wall_height: 1.0
wall_thickness: 0.1
goal_radius: 0.5
max_steps: 4000
walls:
  # outer boundary: hall W west and north, T north, lobby west and north (up to the lift), east, south
  - [[4.05, 6.05], [4.05, 7.05], [-0.05, 7.05], [-0.05, -0.05], [11.65, -0.05], [11.65, 6.70]]
  - [[4.05, 6.05], [8.35, 6.05], [8.35, 6.70], [10.2, 6.70]]
  # the central block: B north, E west, lobby south and west, T south, W east
  - [[4.05, 1.25], [10.35, 1.25], [10.35, 4.15], [8.35, 4.15], [8.35, 4.95], [4.05, 4.95], [4.05, 1.25]]
lifts:
  - {center: [11.0, 7.75], size: [2.0, 1.5], yaw_deg: 90, door_side: "-x", door_width: 0.9}
boxes:   # static obstacles in the hall: the way back weaves east of the first, west of the second
  - {center: [1.5, 5.4], size: [0.8, 0.8, 0.8]}
  - {center: [2.6, 2.9], size: [0.8, 0.8, 0.8]}
labels:
  - {at: [2.6, 0.5], text: "start / finish"}
  - {at: [5.5, 0.95], text: "1.2 m"}
  - {at: [10.95, 3.7], text: "1.2 m"}
  - {at: [5.0, 5.75], text: "1 m"}
  - {at: [11.0, 8.45], text: "lift"}
  - {at: [9.3, 4.7], text: "lobby"}
scenarios:
  - name: circuit
    start: {x: 1.5, y: 1.0, yaw_deg: 0}
    subgoals: [[7.5, 0.6], [11.0, 2.8], [11.0, 7.75], [9.6, 5.5], [6.2, 5.5], [1.1, 2.9], [1.5, 1.0]]
    # the narrow turn is a 0.7 m radius arc (15-degree chords) from B's centre line to 0.1 m left of
    # E's: of the arcs tried (radius 0-0.8 m, entry/exit lines +-0.15 m off centre) only those of
    # radius 0.5-0.8 m ending at x = 10.9-10.95 keep the chair clear; arcs onto E's centre clip the wall
    path: [[1.5, 1.0], [3.0, 0.6], [7.5, 0.6], [10.2, 0.6], [10.381, 0.624], [10.55, 0.694],
           [10.695, 0.805], [10.806, 0.95], [10.876, 1.119], [10.9, 1.3], [10.9, 1.7], [11.0, 2.8],
           [11.0, 7.75], [11.0, 5.5], [9.6, 5.5], [6.2, 5.5], [3.4, 5.5], [2.9, 5.1], [2.7, 4.3],
           [1.5, 3.6], [1.1, 2.9], [1.1, 1.9], [1.5, 1.0]]
