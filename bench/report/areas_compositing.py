"""The compositing areas: kernels against pixman, the compiler's
auto-vectorised loop, memcpy and the in-place triad; speed against error
(kernels and whole frames); the router; the pipeline's latency against the
(p + N - 1) dt model; and the end-to-end frame against N and its floor."""

from .context import Area
from .model import figure, missing, section, side
from .runner import Step, first_json, launches, whole_json
from .stats import summary

# (figure, our benchmark, peer label, peer benchmark, counter)
KERNEL_PAIRS = (
    ("over rgba8", "BM_rgba8/over_best", "pixman (PIXMAN_OP_OVER, a8r8g8b8)", "BM_pixman_over", "Mpx/s"),
    ("over rgba8", "BM_rgba8/over_best", "auto-vectorised loop (-O3 -march=native)", "BM_autovec_over_rgba8", "Mpx/s"),
    ("over rgba8", "BM_rgba8/over_best", "memcpy of the same bytes", "BM_memcpy", "GB/s"),
    ("over rgba8", "BM_rgba8/over_best", "in-place triad (12 B a pixel)", "BM_triad_inplace/rgba8_12B", "GB/s"),
    ("under rgba8", "BM_rgba8/under_best", "in-place triad (12 B a pixel)", "BM_triad_inplace/rgba8_12B", "GB/s"),
    ("over rgba16", "BM_over_rgba16", "in-place triad (24 B a pixel)", "BM_triad_inplace/rgba16_24B", "GB/s"),
    ("over rgba32f", "BM_over_rgba32f/normal", "in-place triad (48 B a pixel)", "BM_triad_inplace/rgba32f_48B", "GB/s"),
    ("depth rgba8", "BM_depth_rgba8", "in-place triad (20 B a pixel)", "BM_triad_inplace/depth_20B", "GB/s"),
)
FRAME_SIZE = "/w:1280/h:1024"


def _bm_values(results, prefix, count, raw_dir):
    """{benchmark name without the size: [counter dict per launch]}, failure, command."""
    docs, failed, command = launches(results, [f"{prefix}.{i}" for i in range(count)], raw_dir, whole_json)
    values = {}
    for doc in docs:
        for b in doc.get("benchmarks", []):
            if b.get("run_type", "iteration") != "iteration":
                continue
            values.setdefault(b["name"], []).append(b)
    return values, failed, command


class Compositor(Area):
    id = "compositor"
    title = "Compositing kernels against pixman, the compiler, memcpy and the triad"

    def steps(self):
        t = self.ctx.min_time
        return [Step(f"compositor.{launch}",
                     [self.ctx.bench("compositor_bench"), f"--benchmark_filter={FRAME_SIZE}$",
                      "--benchmark_format=json", f"--benchmark_min_time={t}"], estimate=15 if self.ctx.quick else 60)
                for launch in range(self.ctx.launches)]

    def section(self, results, raw_dir):
        values, failed, command = _bm_values(results, "compositor", self.ctx.launches, raw_dir)

        def counter(name, key):
            return [b.get(key) for b in values.get(name + FRAME_SIZE, []) if b.get(key) is not None]

        figures = []
        for name, ours, peer_label, peer, key in KERNEL_PAIRS:
            o = side(f"tilewire ({ours})", command, counter(ours, key), failed)
            if values and peer + FRAME_SIZE not in values and not failed:
                p = missing(peer_label, "not in this build (pixman not found?)" if "pixman" in peer else "not run")
            else:
                p = side(peer_label, command, counter(peer, key), failed)
            figures.append(figure(f"{name}, 1280x1024", key, "higher", o, p))
        return section(self.id, self.title, figures,
                       "One core, one 1280x1024 frame per iteration (Google Benchmark, compositor_bench), "
                       f"{self.ctx.launches} launches; GB/s counts the bytes each kernel reads and writes.")


class Accuracy(Area):
    id = "accuracy"
    title = "Speed against error"

    def steps(self):
        c = self.ctx
        reps = "1" if c.smoke else "3" if c.quick else "15"
        out = [Step(f"accuracy.kernels.{launch}", [c.bench("tw-accuracy"), "--json", "--reps", reps],
                    estimate=10 if c.quick else 40) for launch in range(c.launches)]
        frame = [c.bench("tw-accuracy"), "--frame", "--json"]
        if c.quick:
            frame += ["--ranks", "2", "4", "--hard-ranks", "4", "--scenes", "alternating", "depth_ties",
                      "--frames", "5", "--min-seconds", "0.1", "--rounds", "1", "-W", "640", "-H", "512"]
        out.append(Step("accuracy.frame", frame, timeout=3600, estimate=15 if c.quick else 600))
        return out

    def section(self, results, raw_dir):
        docs, failed, command = launches(results, [f"accuracy.kernels.{i}" for i in range(self.ctx.launches)],
                                         raw_dir, lambda text: first_json(text, "tw-accuracy"))
        speed, errors = {}, {}
        for doc in docs:
            for row in doc["results"]:
                k = (row["format"], row["operator"])
                speed.setdefault(k, []).append(row["mpx_per_s"])
                errors[k] = max((e["max_lsb"] for e in row["errors"]), default=0.0)
        figures = [figure(f"{fmt} {op} kernel", "Mpx/s", "higher",
                          side("tilewire", command, v, failed),
                          note=f"worst error {errors[(fmt, op)]:.3g} LSB over the hard cases")
                   for (fmt, op), v in sorted(speed.items())]
        rows, frame_cmd = [], ""
        r = results.get("accuracy.frame")
        if r is not None:
            frame_cmd = r.step.command_text()
            doc = first_json(r.output, "tw-accuracy")
            for row in (doc or {}).get("results", []):
                rows.append([row["op"], str(row["layers"]), row["scene"],
                             f'{row["source"]} / {row["intermediate"]} / {row["display"]}', row["budget"],
                             f'{row["bound_lsb"]:.3g}', f'{row["max_lsb"]:.3g}', f'{row["frame_ms_median"]:.3f}',
                             f'{row["x_speed_first"]:.2f}' if row["x_speed_first"] > 0 else "-"])
            if not rows:
                rows.append(["failed: " + (r.failure(raw_dir) or "no JSON report")] + [""] * 8)
        tables = [{"title": "Whole frames (Pipeline::composite over forked shm ranks): error and time per "
                            "precision budget",
                   "command": frame_cmd,
                   "header": ["op", "layers", "scene", "source / intermediate / display", "budget [LSB]",
                              "bound [LSB]", "max error [LSB]", "frame [ms]", "time / speed-first"],
                   "rows": rows}]
        s = section(self.id, self.title, figures,
                    "Kernel throughput against its worst error over the hard cases (float64 reference), "
                    "per format and operator; then whole frames per error budget.",
                    plots=[("accuracy.png", "Kernel throughput against worst error, per format")])
        s["tables"] = tables
        s["series"] = {"kernels": [[fmt, op, summary(v)["median"], errors[(fmt, op)]]
                                   for (fmt, op), v in sorted(speed.items()) if summary(v)]}
        return s


class Router(Area):
    id = "router"
    title = "Router"

    def steps(self):
        t = self.ctx.min_time
        return [Step(f"router.{launch}", [self.ctx.bench("router_bench"), "--benchmark_format=json",
                                          f"--benchmark_min_time={t}"], estimate=10 if self.ctx.quick else 40)
                for launch in range(self.ctx.launches)]

    def section(self, results, raw_dir):
        values, failed, command = _bm_values(results, "router", self.ctx.launches, raw_dir)
        figures = []
        for name, runs in sorted(values.items()):
            unit = runs[0].get("time_unit", "ns")
            figures.append(figure(name, unit, "lower", side("tilewire", command, [b["real_time"] for b in runs])))
        if failed and not figures:
            figures.append(figure("router_bench", "-", "lower", side("tilewire", command, [], failed)))
        return section(self.id, self.title, figures,
                       "Routing every source of a table, and one rank's routes, for 4,096 and 16,384 "
                       "sources (router_bench), per call.")


class PipelineLatency(Area):
    id = "pipeline_latency"
    title = "Pipeline latency against the (p + N - 1) dt model"

    def __init__(self, ctx):
        super().__init__(ctx)
        self.stages = (2,) if ctx.quick else (2, 4)

    def steps(self):
        c = self.ctx
        return [Step(f"latency.{n}.{launch}", c.twrun(n) + [c.bench("tw-pipeline"), "--mode", "latency",
                                                             "-n", "20" if c.quick else "50", "--json"],
                     estimate=3 if c.quick else 10)
                for launch in range(c.launches) for n in self.stages]

    def section(self, results, raw_dir):
        figures, curves = [], {}
        for n in self.stages:
            docs, failed, command = launches(results, [f"latency.{n}.{i}" for i in range(self.ctx.launches)],
                                             raw_dir, lambda text: first_json(text, "tw-pipeline"))
            measured, model = {}, {}
            for doc in docs:
                for row in doc["results"]:
                    p = int(row["packets"])
                    measured.setdefault(p, []).append(row["latency_us_median"])
                    model.setdefault(p, []).append(row["model_us"])
            for p in sorted(measured):
                figures.append(figure(f"N = {n} stages, {p} packets a tile", "us", "lower",
                                      side("tilewire (measured)", command, measured[p], failed),
                                      side("model (p + N - 1) dt", command, model[p]),
                                      oversubscribed=n > self.ctx.nproc))
            curves[str(n)] = [[p, summary(measured[p])["median"], summary(model[p])["median"]]
                              for p in sorted(measured)]
            if failed and not measured:
                figures.append(figure(f"N = {n} stages", "us", "lower", side("tilewire (measured)", command, [], failed)))
        s = section(self.id, self.title, figures,
                    "Time from a tile's first packet leaving the head stage to its last reaching the "
                    "display, per packet count p, beside the model with dt fitted per run.",
                    plots=[("pipeline_latency.png", "Measured pipeline latency against the model")])
        s["series"] = curves
        return s


class Frame(Area):
    id = "frame"
    title = "End-to-end frame"

    def __init__(self, ctx):
        super().__init__(ctx)
        q = ctx.quick
        self.ranks = (2, 4) if q else (2, 4, 8)
        self.size = ("640", "512") if q else ("1280", "1024")

    def steps(self):
        c = self.ctx
        frames = "20" if c.quick else "50"
        out = []
        for launch in range(c.launches):
            for n in self.ranks:
                out.append(Step(f"frame.{n}.{launch}",
                                c.twrun(n) + [c.bench("tw-pipeline"), "--mode", "frame", "-W", self.size[0],
                                              "-H", self.size[1], "-n", frames, "--json"],
                                estimate=4 if c.quick else 15))
                # IceT 2.2 on the same images (icet_peer, where tools/setup
                # built IceT), its automatic single-image strategy, under mpirun.
                if c.mpi() is None and c.built("icet_peer"):
                    cmd, env = c.mpirun(n)
                    out.append(Step(f"frame.icet.{n}.{launch}",
                                    cmd + [c.bench("icet_peer"), "-W", self.size[0], "-H", self.size[1],
                                           "-n", frames, "--json"], env, estimate=4 if c.quick else 15,
                                    peer=True))
        return out

    def section(self, results, raw_dir):
        figures, curve = [], []
        for n in self.ranks:
            docs, failed, command = launches(results, [f"frame.{n}.{i}" for i in range(self.ctx.launches)],
                                             raw_dir, lambda text: first_json(text, "tw-pipeline"))
            frame, floor, serial = [], [], []
            for doc in docs:
                frame.append(doc["frame_us_median"] / 1000)
                floor.append(doc["floor_ms"])
                serial.append(doc["serial_us_median"])
            over = n > self.ctx.nproc
            name = f"frame {self.size[0]}x{self.size[1]} under, N = {n}"
            figures.append(figure(name, "ms", "lower", side("tilewire", command, frame, failed),
                                  side("this host's floor (copy + kernel rates)", command, floor), oversubscribed=over))
            if self.ctx.built("icet_peer"):
                icet_docs, icet_failed, icet_command = launches(
                    results, [f"frame.icet.{n}.{i}" for i in range(self.ctx.launches)], raw_dir,
                    lambda text: first_json(text, "icet_peer"))
                icet = side("IceT 2.2 (icet_peer, automatic strategy)", icet_command,
                            [d["frame_us_median"] / 1000 for d in icet_docs], icet_failed)
            else:
                icet = missing("IceT 2.2", "not built (tools/setup --tests builds IceT from ../shared/icet)")
            figures.append(figure(name, "ms", "lower", side("tilewire", command, frame, failed), icet,
                                  oversubscribed=over))
            figures.append(figure(f"serial part (barrier, exchange, routing), N = {n}", "us", "lower",
                                  side("tilewire", command, serial, failed), oversubscribed=over))
            if frame:
                curve.append([n, summary(frame)["median"], summary(floor)["median"] if floor else None])
        s = section(self.id, self.title, figures,
                    "tw-pipeline --mode frame: every rank composites a full-VDS image (under), one "
                    "display; the floor is what this host's copy and kernel rates allow for the "
                    "busiest rank.", plots=[("frame_vs_n.png", "Frame time against N")])
        s["series"] = {"frame": curve}
        return s
