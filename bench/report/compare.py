"""--compare OLD.json: every figure of both reports side by side, marked
where it moved by more than its own launch-to-launch spread."""

from .model import figure_keys
from .render import _fmt
from .stats import moved, summary


def compare(old, new, old_name):
    olds, news = figure_keys(old), figure_keys(new)
    rows, moved_count = [], 0
    for key, (f, sd) in news.items():
        if key not in olds:
            continue
        change = moved(olds[key][1]["values"], sd["values"])
        if change is None:
            continue
        factor, is_moved = change
        moved_count += is_moved
        if is_moved:
            better = (factor < 1) == (f["better"] == "lower")
            mark = "**moved: better**" if better else "**moved: worse**"
        else:
            mark = "within spread"
        o, n = summary(olds[key][1]["values"]), summary(sd["values"])
        rows.append(f"| {key[0]} | {key[1]} [{f['unit']}] | {key[2]} | {_fmt(o['median'])} "
                    f"({_fmt(o['min'])}-{_fmt(o['max'])}) | {_fmt(n['median'])} ({_fmt(n['min'])}-{_fmt(n['max'])}) | "
                    f"{factor:.2f} | {mark} |")
    gone = [k for k in olds if k not in news]
    out = [f"## Against {old_name}", "",
           f"{len(rows)} figures in both reports; {moved_count} moved by more than the larger of their two "
           "launch-to-launch spreads (max - min over launches). Earlier report: "
           f"{old.get('date', '?')}, commit {old.get('machine', {}).get('commit', '?')}.", "",
           "| area | figure | side | before: median (min-max) | now: median (min-max) | now / before | |",
           "|---|---|---|---|---|---|---|"] + rows + [""]
    if gone:
        out += [f"Figures of the earlier report not measured now: {len(gone)}.", ""]
    return out, moved_count
