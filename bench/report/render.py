"""The Markdown report: the machine, then one table per area (the figure,
its peer, min / median / max over launches, the ratio), each figure with
the command that produced it, missing and failed sides said as such."""

from .stats import ratio, summary


def _fmt(x):
    if x is None:
        return "-"
    a = abs(x)
    if a >= 1000:
        return f"{x:,.0f}"
    if a >= 100:
        return f"{x:.1f}"
    if a >= 1:
        return f"{x:.3g}" if a < 10 else f"{x:.1f}"
    return f"{x:.3g}"


def side_cell(sd):
    """min / median / max of a side, or why it has none."""
    if sd is None:
        return "-"
    if sd.get("missing"):
        return f"missing: {sd['missing']}"
    s = summary(sd["values"])
    if s is None:
        return f"failed: {sd.get('failed', 'no figure')}"
    text = f"{_fmt(s['min'])} / **{_fmt(s['median'])}** / {_fmt(s['max'])}"
    if sd.get("failed"):
        text += f" (some launches failed: {sd['failed']})"
    return text


def ratio_cell(f):
    peer = f.get("peer")
    if peer is None or peer.get("missing"):
        return "-"
    r = ratio(f["ours"]["values"], peer["values"])
    return "-" if r is None else f"{r:.2f}"


class Commands:
    """Numbers every distinct command once per section: [c1], [c2], ..."""

    def __init__(self):
        self.order = []

    def ref(self, sd):
        cmd = sd.get("command") if sd else None
        if not cmd:
            return ""
        if cmd not in self.order:
            self.order.append(cmd)
        return f"[c{self.order.index(cmd) + 1}]"


def section_markdown(s):
    out = [f"## {s['title']}", ""]
    if s.get("text"):
        out += [s["text"], ""]
    cmds = Commands()
    if s["figures"]:
        out += ["| figure | tilewire: min / **median** / max | peer | peer: min / **median** / max | "
                "tilewire / peer | better | launches | commands |",
                "|---|---|---|---|---|---|---|---|"]
        for f in s["figures"]:
            ours, peer = f["ours"], f.get("peer")
            name = f"{f['name']} [{f['unit']}]"
            if f.get("oversubscribed"):
                name += " (oversubscribed)"
            if f.get("note"):
                name += f"; {f['note']}"
            launches = len(ours["values"])
            if peer is not None and not peer.get("missing"):
                launches = f"{launches} / {len(peer['values'])}"
            refs = " ".join(dict.fromkeys(r for r in (cmds.ref(ours), cmds.ref(peer)) if r))
            out.append(f"| {name} | {side_cell(ours)} ({ours['label']}) | "
                       f"{peer['label'] if peer else '-'} | {side_cell(peer)} | {ratio_cell(f)} | "
                       f"{f['better']} | {launches} | {refs} |")
        out.append("")
    for t in s.get("tables", []):
        out += [f"{t['title']}" + (f" ({cmds.ref(t)})" if t.get("command") else "") + ":", "",
                "| " + " | ".join(t["header"]) + " |", "|" + "---|" * len(t["header"])]
        out += ["| " + " | ".join(r) + " |" for r in t["rows"]]
        out.append("")
    for name, caption in s.get("plots", []):
        out += [f"![{caption}]({name})" if name in s.get("plots_written", []) else
                f"Plot {name} ({caption}): not drawn ({s.get('plots_missing', 'no data')}).", ""]
    for c in s.get("commands", []):
        if c not in cmds.order:
            cmds.order.append(c)
    if cmds.order:
        out += ["Commands:", ""]
        out += [f"- [c{i + 1}] `{c}`" for i, c in enumerate(cmds.order)]
        out.append("")
    return out


def report_markdown(report, comparison=None):
    m = report["machine"]
    out = ["# tilewire benchmark report", "",
           f"Produced by `{report['command']}` on {report['date']} ({report['mode']} run, "
           f"commit {m.get('commit', 'unknown')}); every figure below was measured by the command "
           "named beside it and read from its output; raw outputs are in raw/, the figures in "
           "results.json.", "",
           "| machine | |", "|---|---|",
           f"| CPU | {m['cpu']} |", f"| cores | {m['cores']} |", f"| kernel | {m['kernel']} |",
           f"| OS | {m['os']} |", f"| transport | {m['transport']} |", f"| binding | {m['binding']} |", "",
           f"Runs with more ranks than the {m['cores']} cores are marked oversubscribed. A peer that is "
           "not installed or not built is reported missing; a run that failed is reported failed.", ""]
    if comparison:
        out += comparison
    for s in report["sections"]:
        out += section_markdown(s)
    return "\n".join(out) + "\n"
