"""Your own controller, run against a right-EMA efficiency fault and recorded for the rerun
viewer.

    python examples/own_controller.py [--duration 6] [--out own_controller.rrd]
    rerun own_controller.rrd
"""

import argparse

import numpy as np

import twin


class PiBalance:
    """Any object with reset() and step(t, y) -> currents (A) is a controller. Here: a PI loop
    on dF gives opposite rotor-speed references, a P speed loop with the screw-load
    feedforward gives the currents."""

    def __init__(self, model, kp=4.0, ki=40.0, speed_hz=60.0):
        self.m, self.kp, self.ki = model, kp, ki       # model: twin.design_model(params)
        self.kv = model.motor_inertia_kg_m2 * 2 * np.pi * speed_hz / model.torque_constant_n_m_a

    def reset(self):
        self.integral = 0.0

    def step(self, t, y):
        m = self.m
        e = float(y.tension_n[0] - y.tension_n[1])     # > 0: the left rope carries more
        self.integral += e * m.sample_period_s
        v = self.kp * e + self.ki * self.integral       # rad/s: lower left, raise right
        hold = m.transmission_m_rad * y.ema_force_n / m.torque_constant_n_m_a
        return hold + self.kv * (np.array([-v, v]) - y.motor_speed_rad_s)


if __name__ == "__main__":      # importable: --controller own_controller:PiBalance
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=6.0)
    ap.add_argument("--out", default="own_controller.rrd")
    args = ap.parse_args()

    p = twin.preset("lab")
    fault = twin.Fault("right", "efficiency", 0.5, args.duration / 4, args.duration * 3 / 4)
    r = twin.simulate(p, PiBalance(twin.design_model(p)), faults=[fault],
                      duration_s=args.duration)
    twin.record(r, args.out)
    print(r.metrics())
