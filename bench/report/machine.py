"""What the report ran on: CPU, cores, kernel, transport, binding."""

import os
import platform
import subprocess


def describe(build):
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    info = {
        "cpu": cpu,
        "cores": os.cpu_count() or 1,
        "kernel": platform.release(),
        "os": _os_release(),
        "transport": "shm (the embedded default on one host); ibverbs only with --softroce, in the guest",
        "binding": "tw-run binds rank r to core r mod cores; mpirun --bind-to core (unbound when oversubscribed)",
        "build": build,
    }
    try:
        info["commit"] = subprocess.run(["git", "-C", os.path.dirname(os.path.abspath(build)), "rev-parse",
                                         "--short", "HEAD"], capture_output=True, text=True,
                                        check=False).stdout.strip() or "unknown"
    except OSError:
        info["commit"] = "unknown"
    return info


def _os_release():
    try:
        with open("/etc/os-release") as f:
            for line in f:
                if line.startswith("PRETTY_NAME="):
                    return line.split("=", 1)[1].strip().strip('"')
    except OSError:
        pass
    return platform.system()
