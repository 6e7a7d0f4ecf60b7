"""Cost per sample of the attitude filters (ours and the ahrs package's) and of the EKF steps.

Usage::

    python benchmarks/bench_estimation.py [--samples 20000]

Reported: microseconds per IMU sample for Madgwick and Mahony, sample by sample
(``AttitudeFilter.update``) and over arrays (``AttitudeFilter.run``), beside
``ahrs.filters.Madgwick/Mahony.updateIMU`` when the package is installed; and
microseconds per EKF prediction, pose update and wheel-speed update.  Best of
three rounds.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from forceinv.estimation import AttitudeFilter, AttitudeSettings, PlanarEkf


def best(function, rounds=3) -> float:
    times = []
    for _ in range(rounds):
        started = time.perf_counter()
        function()
        times.append(time.perf_counter() - started)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=20000)
    n = parser.parse_args().samples
    rng = np.random.default_rng(0)
    gyro = 0.1 * rng.standard_normal((n, 3))
    accel = np.array([0.0, 0.0, 9.81]) + 0.1 * rng.standard_normal((n, 3))
    AttitudeFilter().run(gyro[:10], accel[:10], 0.01)  # compile
    for method in ("madgwick", "mahony"):
        settings = AttitudeSettings(method)

        def single(settings=settings):
            f = AttitudeFilter(settings)
            for k in range(n):
                f.update(gyro[k], accel[k], 0.01)

        def batch(settings=settings):
            AttitudeFilter(settings).run(gyro, accel, 0.01)

        print(f"{method:<9} update {best(single) / n * 1e6:8.2f} us/sample   "
              f"run {best(batch) / n * 1e6:8.3f} us/sample")
        try:
            import ahrs
        except ImportError:
            print("  ahrs not installed")
            continue
        reference = (ahrs.filters.Madgwick if method == "madgwick" else ahrs.filters.Mahony)()
        m = min(n, 5000)

        def theirs(reference=reference, m=m):
            q = np.array([1.0, 0.0, 0.0, 0.0])
            for k in range(m):
                q = reference.updateIMU(q, gyr=gyro[k], acc=accel[k], dt=0.01)

        print(f"  ahrs {method:<9} updateIMU {best(theirs) / m * 1e6:8.2f} us/sample")
    ekf = PlanarEkf([0.0, 0.0, 0.0, 5.0, 0.0, 0.0])

    def predict():
        for k in range(n):
            ekf.predict(accel[k, :2], gyro[k, 2], 0.01)

    def pose():
        for _ in range(n // 10):
            ekf.update_pose(ekf.state[:3])

    def wheels():
        for _ in range(n // 10):
            ekf.update_wheel_speeds(rear=float(ekf.state[3]))

    print(f"EKF predict {best(predict) / n * 1e6:8.2f} us   pose update "
          f"{best(pose) / (n // 10) * 1e6:8.2f} us   wheel update "
          f"{best(wheels) / (n // 10) * 1e6:8.2f} us")


if __name__ == "__main__":
    main()
