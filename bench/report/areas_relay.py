"""The image relay's area: the pipeline's frame rate with viewers on the
relay against none (bench/relay_viewers.py, tw-demo --serve), and speed
against error on the wire: encode time, bytes and PSNR per codec and quality
(bench/relay_codecs)."""

from .context import Area
from .model import figure, section, side
from .runner import Step, first_json, launches, whole_json
from .stats import summary


class Relay(Area):
    id = "relay"
    title = "The image relay: frame rate with viewers, speed against error on the wire"

    def __init__(self, ctx):
        super().__init__(ctx)
        q = ctx.quick
        self.viewers = (0, 1) if q else (0, 1, 8)
        self.size = "256x256" if q else "512x512"

    def steps(self):
        c = self.ctx
        codecs = [Step(f"relay.codecs.{launch}",
                       [c.bench("relay_codecs"), "--json", "--iterations", "5" if c.quick else "30",
                        "--sizes", "512x512" if c.quick else "512x512,1920x1080"],
                       estimate=5 if c.quick else 40) for launch in range(c.launches)]
        viewers = Step("relay.viewers",
                       ["/usr/bin/python3", f"{c.repo}/bench/relay_viewers.py", c.build, "--json",
                        "--rounds", "1" if c.quick else str(c.launches), "--frames", "20" if c.quick else "60",
                        "--size", self.size, "--viewers", ",".join(str(v) for v in self.viewers)],
                       timeout=1800, estimate=30 if c.quick else 200)
        return codecs + [viewers]

    def section(self, results, raw_dir):
        figures = []
        docs, failed, command = launches(results, [f"relay.viewers"], raw_dir,
                                         lambda text: first_json(text, "relay_viewers"))
        fps = {row["viewers"]: row["fps"] for doc in docs for row in doc["results"]}
        none = side("no viewers", command, fps.get(0, []), failed)
        for v in self.viewers:
            if v == 0:
                continue
            figures.append(figure(f"tw-demo --serve {self.size}, 4 ranks: frame rate with {v} viewer(s)",
                                  "frames/s", "higher", side(f"{v} viewer(s)", command, fps.get(v, []), failed),
                                  none, oversubscribed=4 > self.ctx.nproc))
        docs, failed, command = launches(results, [f"relay.codecs.{i}" for i in range(self.ctx.launches)],
                                         raw_dir, whole_json)
        rows = {}
        for doc in docs:
            for r in doc.get("results", []):
                key = (f'{r["width"]}x{r["height"]}', r["mode"], r["codec"])
                rows.setdefault(key, {"ms": [], "bytes": r["bytes_per_frame"], "psnr": r["psnr_db"]})
                rows[key]["ms"].append(r["encode_ms_median"])
        for (size, mode, codec), r in rows.items():
            quality = "exact" if r["psnr"] < 0 else f'PSNR {r["psnr"]:.1f} dB'
            figures.append(figure(f"{size} {mode}, {codec}: encode", "ms", "lower",
                                  side("tilewire (TurboJPEG / libpng)", command, r["ms"], failed),
                                  note=f'{r["bytes"] / 1024:.1f} KiB a frame, {quality}'))
        if failed and not rows:
            figures.append(figure("relay_codecs", "ms", "lower", side("tilewire", command, [], failed)))
        s = section(self.id, self.title, figures,
                    "The pipeline's frame rate (tw-demo --serve, 4 ranks) with WebSocket viewers reading "
                    "every frame against none; then per codec and quality the encode time of the demo's "
                    "frame on one core, its bytes and its PSNR against the uncompressed frame.")
        s["series"] = {"codecs": [[size, mode, codec, summary(r["ms"])["median"], r["bytes"], r["psnr"]]
                                  for (size, mode, codec), r in rows.items() if summary(r["ms"])]}
        return s
