# Procedural training buildings (wcrl/sim/generator.py): each chair gets a new generated building every
# `regenerate_every` episodes; episodes start at a random free pose (any heading) and chain `n_goals`
# goals 2-8 m apart, reachable on the inflated occupancy grid. Mixed with world files by
# `train.worlds: {procedural: 0.7, wst_train: 0.3}` (+experiment=generalist).
name: procedural
file: null
max_steps: null   # null: generator.max_steps
generator:
  rows: [2, 3]              # macro cells of cell_size m; rooms, halls and corridor junctions
  cols: [2, 4]
  cell_size: 5.0
  corridor_width: [1.0, 2.0]
  junction_min: 1.5         # m: corridor junction squares (turns, T-junctions) at least this wide
  door_width: [0.9, 1.2]    # doorways in end walls (corridor into a room, room to room) and side walls (side rooms)
  room_p: 0.45
  hall_p: 0.3               # of the rooms: whole-cell open halls (two neighbouring halls may join into one)
  open_hall_p: 0.5          # a building gets one open hall of 2 x 2 cells (~9 x 9 m, pillars only): open space past the sonars' 3 m
  open_hall_pillars: [0, 1] # per cell of the open hall
  loop_p: 0.15
  stub_p: 0.25              # dead-end stubs
  ramp_p: 0.35              # up-platform-down ramps on straight corridor stretches
  side_room_p: 0.4
  incline: [0.05, 0.10]
  tables: [0, 2]            # per room: tables to drive under (0.75 m) or round (0.5 m)
  beds: [0, 1]
  pillars: [0, 2]
  door_keepout: 1.3
  mirror_p: 0.5
  resolution: 0.05
  wall_thickness: 0.1
  wall_height: 1.0
  inflate: 0.34              # m: the chair half-width 0.32 + slack (a 0.9 m door keeps a free lane on the 5 cm grid)
  n_goals: 3
  goal_distance: [2.0, 8.0]
  goal_clearance: 0.45
  goal_radius: 0.5
  start_clearance: 0.95       # m: starts where the turn in place fits (0.86 m sweep radius about the axle), any heading
  max_path_ratio: 1.5        # a goal is at most this path length (A* on the inflated grid) over its straight-line
                             #   distance from the previous one: round a corner, not back through another door
  max_steps: 1500
  regenerate_every: 20
