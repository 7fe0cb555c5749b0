"""The report's plots, drawn from each section's series (so a results.json
can be drawn again): PNG files beside REPORT.md, matplotlib (Debian's
python3-matplotlib) with the Agg backend."""


def available():
    try:
        import matplotlib  # noqa: F401
        return None
    except ImportError:
        return "matplotlib not installed (apt-get install python3-matplotlib)"


def draw(report, out_dir):
    """Draws what it can; marks each section's plots written or missing."""
    why = available()
    for s in report["sections"]:
        s["plots_written"] = []
        if why:
            s["plots_missing"] = why
    if why:
        return
    import os

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    drawers = {"pingpong": _pingpong, "barrier": _barrier, "accuracy": _accuracy,
               "pipeline_latency": _pipeline_latency, "frame": _frame}
    for s in report["sections"]:
        fn = drawers.get(s["id"])
        if fn is None or not s.get("series"):
            s["plots_missing"] = "no data"
            continue
        for name, fig in fn(plt, s["series"], report["machine"]):
            fig.savefig(os.path.join(out_dir, name), dpi=110, bbox_inches="tight")
            plt.close(fig)
            s["plots_written"].append(name)


def _axes(ax, xlabel, ylabel, title=None, logx=True, logy=True, legend=8):
    """The axes every plot here shares: log scales, labels, a light grid."""
    if logx:
        ax.set_xscale("log", base=2)
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=legend)


def _pingpong(plt, series, machine):
    for mode, name, ylabel in (("lat", "pingpong_latency.png", "half round trip [us]"),
                               ("bw", "pingpong_bandwidth.png", "bandwidth [GB/s]")):
        if not series.get(mode):
            continue
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for label, pts in sorted(series[mode].items()):
            pts = sorted(pts)
            ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", ms=3, label=label)
        _axes(ax, "message size [bytes]", ylabel, f"shm ping-pong, {machine['cpu']}, medians over launches")
        yield name, fig


def _barrier(plt, series, machine):
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for alg, pts in sorted(series.get("measured", {}).items()):
        pts = sorted(pts)
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=f"measured: {alg}")
    for kind, pts in sorted(series.get("model", {}).items()):
        if pts:
            ax.plot([p[0] for p in pts], [p[1] for p in pts], ls="--", label=f"model: {kind} barrier")
            ax.plot([p[0] for p in pts], [p[1] + p[2] for p in pts], ls=":", label=f"model: {kind} barrier + exchange")
    _axes(ax, "ranks N", "latency [us]", "barrier and exchange: measured here, the model (shm hop) to 65,536 ranks",
          legend=7)
    yield "barrier.png", fig


def _accuracy(plt, series, machine):
    pts = series.get("kernels", [])
    if not pts:
        return
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for fmt in sorted({p[0] for p in pts}):
        mine = [p for p in pts if p[0] == fmt]
        ax.scatter([max(p[3], 1e-3) for p in mine], [p[2] for p in mine], label=fmt)
        for p in mine:
            ax.annotate(p[1], (max(p[3], 1e-3), p[2]), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.set_xscale("log")
    _axes(ax, "worst error over the hard cases [8-bit LSB] (0 drawn at 1e-3)", "throughput [Mpx/s]",
          "compositing kernels: speed against error", logx=False, logy=False)
    yield "accuracy.png", fig


def _pipeline_latency(plt, series, machine):
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for n, pts in sorted(series.items()):
        pts = sorted(pts)
        line, = ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=f"measured, N = {n}")
        ax.plot([p[0] for p in pts], [p[2] for p in pts], ls="--", color=line.get_color(),
                label=f"model (p + N - 1) dt, N = {n}")
    _axes(ax, "packets per tile p", "latency [us]")
    yield "pipeline_latency.png", fig


def _frame(plt, series, machine):
    pts = sorted(series.get("frame", []))
    if not pts:
        return
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label="tilewire frame (median)")
    ax.plot([p[0] for p in pts if p[2]], [p[2] for p in pts if p[2]], ls="--", label="this host's floor")
    for p in pts:
        if p[0] > machine["cores"]:
            ax.annotate("oversubscribed", (p[0], p[1]), fontsize=7, xytext=(3, 3), textcoords="offset points")
    _axes(ax, "ranks N", "frame time [ms]", logx=False, logy=False)
    yield "frame_vs_n.png", fig
