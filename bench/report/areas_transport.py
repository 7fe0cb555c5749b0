"""The transport areas: ping-pong on shm against the raw floor, UCX and Open
MPI; the barrier and the routing-record exchange against MPI_Barrier and
MPI_Allgather, with the scaling model's prediction to 65,536 ranks; and, with
--softroce, perftest and UCX beside tilewire inside the soft-RoCE guest."""

import re

from .context import Area
from .model import figure, missing, section, side
from .runner import Step, first_json, launches
from .stats import summary

LATENCY_SIZES = (8, 4096, 65536)
BANDWIDTH_SIZE = 4 << 20


class PingPong(Area):
    id = "pingpong"
    title = "Ping-pong on shared memory"

    def __init__(self, ctx):
        super().__init__(ctx)
        q = ctx.quick
        self.lat_n, self.bw_n, self.touch_n = ((200, 20, 20) if ctx.smoke else (1000, 50, 50) if q
                                               else (10000, 200, 200))
        c = ctx
        self.sides = [("tilewire", None, c.twrun(2) + [c.bench("tw-pingpong"), "-d", "shm"], {}),
                      ("raw floor (shm_floor)", None, [c.bench("shm_floor")], {}),
                      ("UCX (ucx_pingpong, sm)", c.ucx(),
                       c.twrun(2) + [c.bench("ucx_pingpong")], {"UCX_TLS": "sm,self"})]
        mpi_cmd, mpi_env = c.mpirun(2)
        self.sides.append(("Open MPI (mpi_pingpong)", c.mpi(), mpi_cmd + [c.bench("mpi_pingpong")], mpi_env))

    def modes(self, label):
        out = [("lat", ["-a", "-n", str(self.lat_n)]), ("bw", ["--bw", "-a", "-n", str(self.bw_n)])]
        if not label.startswith("Open MPI"):  # mpi_pingpong has no touch mode
            out.append(("touch", ["--bw", "--touch", "-s", str(BANDWIDTH_SIZE), "-n", str(self.touch_n)]))
        return out

    def steps(self):
        out = []
        for launch in range(self.ctx.launches):
            for label, why, cmd, env in self.sides:
                if why:
                    continue
                for mode, args in self.modes(label):
                    out.append(Step(self.key(mode, label, launch), cmd + args + ["--json"],
                                    {**env, **self.ctx.latency_env},
                                    estimate=8 if mode != "touch" else 3,
                                    peer=label.startswith(("UCX", "Open MPI"))))
        return out

    @staticmethod
    def key(mode, label, launch):
        return f"pingpong.{mode}.{label.split()[0].lower()}.{launch}"

    def rows(self, results, mode, label, raw_dir):
        """{bytes: [value per launch]} and the first failure, for one side and mode."""
        field = "t_typical_us" if mode == "lat" else "bw_avg_GBps"
        docs, failed, command = launches(results, [self.key(mode, label, i) for i in range(self.ctx.launches)],
                                         raw_dir, first_json)
        rows = {}
        for doc in docs:
            for row in doc.get("results", []):
                rows.setdefault(row["bytes"], []).append(row[field])
        return rows, failed, command

    def section(self, results, raw_dir):
        figures, curves = [], {}
        per_side = {}
        for label, why, _, _ in self.sides:
            for mode in ("lat", "bw", "touch"):
                per_side[(label, mode)] = (why, *self.rows(results, mode, label, raw_dir)) if not why else (why, {}, None, None)
        ours = self.sides[0][0]

        def side_of(label, mode, size):
            why, rows, failed, command = per_side[(label, mode)]
            if why:
                return missing(label, why)
            if mode == "touch" and label.startswith("Open MPI"):
                return missing(label, "no such mode in mpi_pingpong")
            return side(label, command, rows.get(size, []), failed)

        specs = [(f"{s} B half round trip", "lat", s, "us", "lower") for s in LATENCY_SIZES]
        specs.append(("4 MiB bandwidth", "bw", BANDWIDTH_SIZE, "GB/s", "higher"))
        specs.append(("4 MiB bandwidth, the receiver reads every byte", "touch", BANDWIDTH_SIZE, "GB/s", "higher"))
        for name, mode, size, unit, better in specs:
            for label, _, _, _ in self.sides[1:]:
                figures.append(figure(name, unit, better, side_of(ours, mode, size), side_of(label, mode, size)))
        for label, why, _, _ in self.sides:
            for mode in ("lat", "bw"):
                _, rows, _, _ = per_side[(label, mode)]
                if rows:
                    curves.setdefault(mode, {})[label] = {
                        size: summary(v)["median"] for size, v in sorted(rows.items()) if summary(v)}
        series = {mode: {label: [[size, v] for size, v in c.items()] for label, c in per.items()}
                  for mode, per in curves.items()}
        text = ("Two ranks pinned to cores 0 and 1 (tw-run's binding; mpirun --bind-to core), "
                f"{self.ctx.launches} interleaved launches; latency is the typical half round trip of "
                f"{self.lat_n} iterations, polling the last byte (MPI: MPI_Send/MPI_Recv); "
                "bandwidth streams unsignaled writes (MPI: MPI_Isend, window 64).")
        s = section(self.id, self.title, figures, text,
                    plots=[("pingpong_latency.png", "Half round trip against message size"),
                           ("pingpong_bandwidth.png", "Bandwidth against message size")])
        s["series"] = series
        return s


class Barrier(Area):
    id = "barrier"
    title = "Barrier and routing-record exchange"

    def __init__(self, ctx):
        super().__init__(ctx)
        self.ranks = (2, 4, 8)
        self.iters = 2000 if ctx.quick else 10000

    def steps(self):
        out = []
        c = self.ctx
        for launch in range(c.launches):
            for n in self.ranks:
                out.append(Step(f"barrier.tw.{n}.{launch}",
                                c.twrun(n) + [c.bench("tw-barrier"), "-k", "4", "-n", str(self.iters),
                                              "--warmup", str(self.iters // 10), "--json"], estimate=4))
                if c.mpi() is None:
                    cmd, env = c.mpirun(n)
                    out.append(Step(f"barrier.mpi.{n}.{launch}",
                                    cmd + [c.bench("mpi_barrier"), "-n", str(self.iters), "--warmup",
                                           str(self.iters // 10), "--json"], env, estimate=4, peer=True))
        out.append(Step("barrier.model", [c.bench("tw-barrier-model"), "--preset", "shm", "-k", "4", "-N"]
                        + [str(1 << e) for e in range(1, 17)], estimate=1))
        return out

    def collect(self, results, who, n, raw_dir):
        docs, failed, command = launches(results, [f"barrier.{who}.{n}.{i}" for i in range(self.ctx.launches)],
                                         raw_dir, first_json)
        values = {}
        for doc in docs:
            for row in doc.get("results", []):
                values.setdefault(row.get("algorithm") or row.get("operation"), []).append(row["t_median_us"])
        return values, failed, command

    def section(self, results, raw_dir):
        figures = []
        measured = {}
        mpi_why = self.ctx.mpi()
        for n in self.ranks:
            tw, tw_failed, tw_cmd = self.collect(results, "tw", n, raw_dir)
            mpi, mpi_failed, mpi_cmd = self.collect(results, "mpi", n, raw_dir)
            over = n > self.ctx.nproc
            for ours_alg, peer_op, what in (("tree", "MPI_Barrier", "barrier"),
                                            ("dissemination", "MPI_Barrier", "barrier"),
                                            ("tree+exchange", "MPI_Allgather", "exchange"),
                                            ("dissem+exchange", "MPI_Allgather", "exchange")):
                ours = side(f"tilewire {ours_alg}", tw_cmd, tw.get(ours_alg, []), tw_failed)
                peer = (missing(f"Open MPI {peer_op}", mpi_why) if mpi_why
                        else side(f"Open MPI {peer_op}", mpi_cmd, mpi.get(peer_op, []), mpi_failed))
                figures.append(figure(f"{what}, N = {n}", "us", "lower", ours, peer, oversubscribed=over))
            for k, v in list(tw.items()) + list(mpi.items()):
                if summary(v):
                    measured.setdefault(k, []).append([n, summary(v)["median"]])
        model = results.get("barrier.model")
        predicted = parse_barrier_model(model)
        text = ("Median of each launch's barriers (tw-barrier: k = 4 tree and dissemination, each with "
                "and without the 32-byte routing records; mpi_barrier: MPI_Barrier, MPI_Allgather of "
                "the same records), " + f"{self.ctx.launches} interleaved launches. "
                "The plot adds the scaling model (tw-barrier-model --preset shm) to 65,536 ranks.")
        s = section(self.id, self.title, figures, text,
                    plots=[("barrier.png", "Barrier and exchange latency against N: measured and the model")],
                    commands=[model.step.command_text()] if model else [])
        s["series"] = {"measured": measured,
                       "model": {k: [[n, b, e] for n, (b, e) in sorted(v.items())] for k, v in predicted.items()}}
        return s


def parse_barrier_model(result):
    """tw-barrier-model's table: {"tree"|"dissemination": {N: (barrier_us, exchange_us)}}."""
    out = {"tree": {}, "dissemination": {}}
    if result is None or not result.ok:
        return out
    row = re.compile(r"^\s*(\d+)\s+(\d+|dis)\s+\d+\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)")
    for line in result.output.splitlines():
        m = row.match(line)
        if m:
            kind = "dissemination" if m.group(2) == "dis" else "tree"
            out[kind][int(m.group(1))] = (float(m.group(3)), float(m.group(4)))
    return out


class SoftRoce(Area):
    id = "softroce"
    title = "Soft-RoCE guest: perftest and UCX beside tilewire"

    def steps(self):
        if not self.ctx.softroce:
            return []
        rounds = "2" if self.ctx.quick else "3"
        return [Step("softroce.perftest", ["bash", f"{self.ctx.repo}/bench/perftest_side_by_side.sh",
                                           self.ctx.build, rounds], timeout=1800, estimate=120, peer=True)]

    def section(self, results, raw_dir):
        if not self.ctx.softroce:
            return section(self.id, self.title, [], "Not run: pass --softroce (boots the qemu guest).")
        r = results.get("softroce.perftest")
        per_round = {}
        if r is not None and r.ok:
            m = re.search(r"^per round: (.*)$", r.output, re.M)
            if m:
                for part in m.group(1).split("|"):
                    words = part.split()
                    per_round[" ".join(words[:2])] = [float(w) for w in words[2:] if _number(w)]
        cmd = r.step.command_text() if r else ""
        failed = None if r is None or (r.ok and per_round) else (r.failure(raw_dir) or "no summary")
        figures = []
        for name, unit, better, ours_key, peer_key, peer_label in (
                ("write latency 2 B, typical", "us", "lower", "tw lat", "perftest lat", "perftest ib_write_lat"),
                ("write bandwidth 64 KiB", "MB/s", "higher", "tw bw", "perftest bw", "perftest ib_write_bw"),
                ("put latency 2 B, typical", "us", "lower", "tw lat", "ucx lat", "UCX (ucx_pingpong, rc_verbs)"),
                ("put bandwidth 64 KiB", "MB/s", "higher", "tw bw", "ucx bw", "UCX (ucx_pingpong, rc_verbs)")):
            figures.append(figure(name, unit, better, side("tilewire (ibverbs, rxe)", cmd, per_round.get(ours_key, []), failed),
                                  side(peer_label, cmd, per_round.get(peer_key, []), failed)))
        return section(self.id, self.title, figures,
                       "Inside one soft-RoCE guest (rxe1 -> rxe0 across a veth), rounds interleaved; "
                       "software emulation: a functional comparison, rounds swing by 20%.")


def _number(w):
    try:
        float(w)
        return True
    except ValueError:
        return False
