# Vehicle model "van": a procedural box car (body, glass cabin, four wheels), metres,
# vehicle frame x forward, y left, z up, origin at the centre of the wheels' ground contact.
name: van
class: vehicle
weight: 0.20                 # relative share of the vehicle slots
procedural:
  length: 5.0
  width: 2.00
  body_z: [0.34, 1.25]   # body box bottom, top
  cabin_len: 3.3
  cabin_top: 1.95
  wheel_r: 0.32
