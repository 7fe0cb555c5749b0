"""The report's data: sections of figures, each figure one quantity with
tilewire's launches and, where a peer exists, the peer's, every side with
the command that produced it. Missing and failed sides are kept as such,
never dropped. This is what results.json holds."""


def side(label, command, values, failed=None):
    """A measured side: `values` one number per launch."""
    s = {"label": label, "command": command, "values": list(values)}
    if failed:
        s["failed"] = failed
    return s


def missing(label, why):
    """A peer that could not run here (not installed, not built)."""
    return {"label": label, "missing": why, "values": []}


def figure(name, unit, better, ours, peer=None, oversubscribed=False, note=None):
    f = {"name": name, "unit": unit, "better": better, "ours": ours}
    if peer is not None:
        f["peer"] = peer
    if oversubscribed:
        f["oversubscribed"] = True
    if note:
        f["note"] = note
    return f


def section(sid, title, figures, text=None, plots=None, commands=None):
    return {
        "id": sid,
        "title": title,
        "text": text or "",
        "figures": figures,
        "plots": plots or [],
        "commands": commands or [],
    }


def figure_keys(report):
    """Every side of every figure by a stable key: (section, figure, side label)."""
    out = {}
    for s in report["sections"]:
        for f in s["figures"]:
            for role in ("ours", "peer"):
                sd = f.get(role)
                if sd is not None:
                    out[(s["id"], f["name"], sd["label"])] = (f, sd)
    return out
