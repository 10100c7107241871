"""The Ray cluster this project's sweeps and benchmarks run on: a running cluster's address (probed), or a local
instance sized to this machine (:mod:`training.tune`, ``training.benchmark --ray``)."""

from __future__ import annotations

import os

from fracdamp_env.util.extras import require_extra


def ray_address_or_env(address: str | None) -> str | None:
    """``address``, else RAY_ADDRESS, else None; probed (:func:`training.cli.check_ray_address`: ValueError
    naming 'address' or RAY_ADDRESS in seconds where Ray would retry for 90 s)."""
    from .cli import check_ray_address

    if address:
        return check_ray_address(address, "'address'")
    env = os.environ.get("RAY_ADDRESS") or None
    return check_ray_address(env, "the environment variable RAY_ADDRESS") if env else None


def ray_init(address: str | None, num_cpus: int | None) -> None:
    """Join ``address`` (or RAY_ADDRESS), else start a local instance sized to ``num_cpus`` or this machine."""
    require_extra("tune", "Ray (training.tune, training.benchmark --ray)")
    import ray


    address = ray_address_or_env(address)
    if address:
        ray.init(address=address, log_to_driver=False)
        print(f"joined the Ray cluster at {address}: {ray.cluster_resources().get('CPU', 0):g} CPUs", flush=True)
    else:
        from .runs import cpu_count

        ray.init(num_cpus=int(num_cpus or cpu_count()), include_dashboard=False, log_to_driver=False)
        start_watchdog()


def start_watchdog() -> None:
    """Start :mod:`training.ray_watchdog` for this process (Linux), in a session of its own: if this process dies
    in any way, SIGKILL included, the local Ray instance it started is ended too."""
    import subprocess
    import sys

    if not os.path.isdir("/proc"):
        return
    subprocess.Popen([sys.executable, "-m", "training.ray_watchdog", str(os.getpid())], start_new_session=True,
                     stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                     cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
