# Car paint colours (linear RGB); each vehicle slot draws one (scene texture car_<index>).
colours:
  - [0.85, 0.85, 0.86]
  - [0.08, 0.08, 0.09]
  - [0.55, 0.56, 0.58]
  - [0.60, 0.08, 0.07]
  - [0.10, 0.18, 0.45]
  - [0.80, 0.70, 0.30]
  - [0.20, 0.35, 0.22]
  - [0.92, 0.92, 0.90]
