# Control laws for the built-in GTA, included by the GTA decks.
#
# Actuator: third order, 20 Hz bandwidth, (2 pi 20)^3 / (s + 2 pi 20)^3, both ailerons
# together (the model's symmetric "aileron" surface).
# eq48: the seed's Eq. (48) shape, a 100 rad/s low-pass and a notch at 200 rad/s (32 Hz,
# the fuselage bending mode): T(s) = K 100/(s + 100) (s^2 + 10 s + 4e4)/(s^2 + 200 s + 4e4).
# The seed's gain 8e5 is in units it does not state; K = -3e-3 rad per m/s^2 (DC) is chosen
# by the seed's own design rule: the largest gain whose aileron deflection stays within
# 20 deg in the seed's 11 Hz, 100 ft/s 1-cos gust (negative: ailerons up for a tip up).
format: gustloads-deck/1
control_laws:
  eq48:
    actuators:
      - name: aileron_actuator
        surfaces: [aileron]
        num: [1984401.7075]
        den: [1.0, 376.99111843, 47374.1011, 1984401.7075]
    sensors: [wingtip_acc]
    controller:
      transfer_function:
        num: [-0.3, -3.0, -12000.0]
        den: [1.0, 300.0, 60000.0, 4000000.0]
# fin-damper: a lateral law on the rudder (same actuator, rudder trailing edge to -y positive),
# fed by the fin-tip lateral accelerometer through a leaky integrator (a fin velocity):
# T(s) = -0.05 / (s + 2) rad per m/s^2. Negative: the rudder pushes the fin against its own
# lateral velocity, damping fin bending (4.7 Hz); the opposite sign is unstable.
  fin-damper:
    actuators:
      - name: rudder_actuator
        surfaces: [rudder]
        num: [1984401.7075]
        den: [1.0, 376.99111843, 47374.1011, 1984401.7075]
    sensors: [fintip_lateral_acc]
    controller:
      transfer_function:
        num: [-0.05]
        den: [1.0, 2.0]
