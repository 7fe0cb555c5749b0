"""What every area needs to plan its runs: the build, the mode's sizes and
launch counts, and which peers this machine has."""

import os
import shutil


class Context:
    def __init__(self, build, quick, softroce, repo, smoke=False):
        self.build = build
        self.repo = repo
        # smoke: the quick run cut to one launch and the least work that
        # still gives every figure a value (the test suite's check that the
        # report and every benchmark it reads still fit together).
        self.smoke = smoke
        self.quick = quick or smoke
        self.softroce = softroce
        self.nproc = os.cpu_count() or 1
        self.launches = 1 if smoke else 2 if quick else 5
        # Google Benchmark's --benchmark_min_time, seconds.
        self.min_time = "0.002" if smoke else "0.05" if quick else "0.5"
        # The latency loops' receive poll: chosen by trials of their own,
        # which a smoke run skips (TW_BENCH_PAUSES fixes the count).
        self.latency_env = {"TW_BENCH_PAUSES": "1"} if smoke else {}

    def bench(self, name):
        return os.path.join(self.build, "bench", name)

    def tool(self, name):
        return os.path.join(self.build, "tools", name)

    def built(self, name, where="bench"):
        return os.access(os.path.join(self.build, where, name), os.X_OK)

    def mpi(self):
        """None if the MPI peers can run here, else why not."""
        if shutil.which("mpirun") is None:
            return "not installed (mpirun not found; apt-get install openmpi-bin libopenmpi-dev)"
        if not self.built("mpi_pingpong"):
            return "not built (configure with MPI found: TW_WITH_MPI)"
        return None

    def ucx(self):
        if not self.built("ucx_pingpong"):
            return "not built (configure with UCX found: apt-get install libucx-dev; TW_WITH_UCX)"
        return None

    def mpirun(self, n):
        cmd = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", str(n)]
        env = {}
        if n > self.nproc:
            env["OMPI_MCA_mpi_yield_when_idle"] = "1"
        else:
            cmd += ["--bind-to", "core"]
        return cmd, env

    def twrun(self, n):
        return [self.tool("tw-run"), "-n", str(n), "--timeout", "600"]


class Area:
    """One area of the report: steps() plans its runs, section() reads them
    back into figures (after every run of the report has finished)."""

    id = ""
    title = ""

    def __init__(self, ctx):
        self.ctx = ctx

    def steps(self):
        raise NotImplementedError

    def section(self, results, raw_dir):
        raise NotImplementedError
