"""The rates every part of the loop shares (paper Sec. 4: GPS's dt = 0.05 s, T = 100).

One place for them, so that demos, GPS, the closed loop and evaluation
cannot drift apart.
"""

#: Control period [s]: the policy, the local controllers and the demo recorder step at 20 Hz.
CONTROL_DT = 0.05
#: Time steps per episode (GPS's T).
HORIZON = 100
#: Episode length [s].
EPISODE_S = HORIZON * CONTROL_DT
