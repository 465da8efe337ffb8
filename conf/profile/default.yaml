# @package _global_
# The README demo: tens of minutes on 2 CPU cores.
profile:
  name: default
  description: 320x240, 4 City + 2 Neighborhood sessions, for a laptop-class CPU
sim:
  width: 320
  height: 240
  frames_per_session: 150
  sessions: {city: 4, neighborhood: 2}
