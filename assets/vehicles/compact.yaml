# Vehicle model "compact": a procedural box car (body, glass cabin, four wheels), metres,
# vehicle frame x forward, y left, z up, origin at the centre of the wheels' ground contact.
name: compact
class: vehicle
weight: 0.35                 # relative share of the vehicle slots
procedural:
  length: 3.9
  width: 1.72
  body_z: [0.30, 0.95]   # body box bottom, top
  cabin_len: 2.0
  cabin_top: 1.45
  wheel_r: 0.32
