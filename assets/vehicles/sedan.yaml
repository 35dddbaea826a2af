# Vehicle model "sedan": a procedural box car (body, glass cabin, four wheels), metres,
# vehicle frame x forward, y left, z up, origin at the centre of the wheels' ground contact.
name: sedan
class: vehicle
weight: 0.45                 # relative share of the vehicle slots
procedural:
  length: 4.6
  width: 1.82
  body_z: [0.32, 1.00]   # body box bottom, top
  cabin_len: 2.4
  cabin_top: 1.47
  wheel_r: 0.32
