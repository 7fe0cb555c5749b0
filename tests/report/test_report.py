"""The benchmark report's (bench/report/) reading and tables, on outputs
recorded from a real quick run (tests/report/recorded/: the raw files it wrote, with the
build path replaced by BUILD): the figures it reads back, the ratios and
medians it computes, how a missing or failed peer shows, and --compare."""

import json
import os
import unittest

from bench.report import stats
from bench.report.areas_compositing import Frame
from bench.report.areas_relay import Relay
from bench.report.areas_transport import Barrier, PingPong, parse_barrier_model
from bench.report.compare import compare
from bench.report.context import Context
from bench.report.render import report_markdown, side_cell
from bench.report.runner import Result, Step, first_json, json_objects

HERE = os.path.dirname(os.path.abspath(__file__))


def recorded():
    """{step key: Result} from the recorded raw outputs."""
    out = {}
    rec = os.path.join(HERE, "recorded")
    for name in os.listdir(rec):
        with open(os.path.join(rec, name)) as f:
            first, text = f.read().split("\n", 1)
        key = name[:-len(".txt")]
        out[key] = Result(Step(key, first[2:], shell=True), 0, text, 1.0)
    return out


class QuickContext(Context):
    """The recorded run's context: quick, 2 launches, 2 cores; UCX and MPI
    as the flags say, whatever this machine has."""

    def __init__(self, ucx=True, mpi=True):
        super().__init__("BUILD", quick=True, softroce=False, repo=".")
        self.nproc = 2
        self._ucx, self._mpi = ucx, mpi

    def ucx(self):
        return None if self._ucx else "not built (test)"

    def mpi(self):
        return None if self._mpi else "not installed (test)"


def typical(results, key, size):
    doc = first_json(results[key].output)
    return next(r["t_typical_us"] for r in doc["results"] if r["bytes"] == size)


class Stats(unittest.TestCase):
    def test_median_odd_even(self):
        self.assertEqual(stats.median([3, 1, 2]), 2)
        self.assertEqual(stats.median([4, 1, 3, 2]), 2.5)
        self.assertRaises(ValueError, stats.median, [])

    def test_summary_drops_missing_launches(self):
        self.assertEqual(stats.summary([2.0, None, 4.0]), {"min": 2.0, "median": 3.0, "max": 4.0, "launches": 2})
        self.assertIsNone(stats.summary([]))

    def test_ratio_of_medians(self):
        self.assertAlmostEqual(stats.ratio([1, 2, 3], [4, 4, 100]), 0.5)
        self.assertIsNone(stats.ratio([1.0], []))

    def test_moved_is_beyond_the_larger_spread(self):
        change, moved = stats.moved([10, 12], [11.5, 12.5])  # medians 11 -> 12, spreads 2 and 1
        self.assertAlmostEqual(change, 12 / 11)
        self.assertFalse(moved)
        self.assertTrue(stats.moved([10, 10.5], [12, 12.2])[1])
        self.assertTrue(stats.moved([10], [10.1])[1])  # measured once: no spread to hide in
        self.assertIsNone(stats.moved([], [1]))


class Reading(unittest.TestCase):
    def test_rank_prefix_is_stripped(self):
        objs = json_objects('tw-run: 2 ranks\n[0] {"program":"x","a":1}\n[1] noise\n{"b":2}\n')
        self.assertEqual(objs, [{"program": "x", "a": 1}, {"b": 2}])

    def test_pingpong_figures_are_the_recorded_medians(self):
        results = recorded()
        s = PingPong(QuickContext()).section(results, "raw")
        f = next(f for f in s["figures"] if f["name"] == "8 B half round trip" and f["peer"]["label"].startswith("UCX"))
        ours = [typical(results, f"pingpong.lat.tilewire.{i}", 8) for i in (0, 1)]
        ucx = [typical(results, f"pingpong.lat.ucx.{i}", 8) for i in (0, 1)]
        self.assertEqual(f["ours"]["values"], ours)
        self.assertEqual(f["peer"]["values"], ucx)
        self.assertAlmostEqual(stats.ratio(f["ours"]["values"], f["peer"]["values"]),
                               stats.median(ours) / stats.median(ucx))
        self.assertIn("tw-pingpong -d shm -a -n 1000 --json", f["ours"]["command"])
        # The latency curves of all four sides, every size of the sweep.
        self.assertEqual(set(s["series"]["lat"]), {"tilewire", "raw floor (shm_floor)", "UCX (ucx_pingpong, sm)",
                                                   "Open MPI (mpi_pingpong)"})
        self.assertEqual(len(s["series"]["lat"]["tilewire"]), 23)

    def test_a_peer_not_built_is_missing_not_dropped(self):
        s = PingPong(QuickContext(ucx=False)).section(recorded(), "raw")
        ucx = [f for f in s["figures"] if f["peer"]["label"].startswith("UCX")]
        self.assertEqual(len(ucx), 5)
        for f in ucx:
            self.assertEqual(f["peer"]["missing"], "not built (test)")
        self.assertNotIn("pingpong.lat.ucx.0", [st.key for st in PingPong(QuickContext(ucx=False)).steps()])

    def test_a_run_without_output_is_failed(self):
        results = recorded()
        results["pingpong.bw.tilewire.0"] = Result(Step("pingpong.bw.tilewire.0", "false", shell=True), 3, "", 0.1)
        s = PingPong(QuickContext()).section(results, "raw")
        f = next(f for f in s["figures"] if f["name"] == "4 MiB bandwidth")
        self.assertIn("exit status 3", f["ours"]["failed"])
        self.assertTrue(side_cell(f["ours"]).startswith("failed: exit status 3"))

    def test_barrier_against_mpi_and_the_model(self):
        results = recorded()
        s = Barrier(QuickContext()).section(results, "raw")
        f = next(f for f in s["figures"] if f["name"] == "barrier, N = 4" and f["ours"]["label"] == "tilewire tree")
        self.assertTrue(f["oversubscribed"])  # 4 ranks on the recorded run's 2 cores
        want = [next(r["t_median_us"] for r in first_json(results[f"barrier.tw.4.{i}"].output)["results"]
                     if r["algorithm"] == "tree") for i in (0, 1)]
        self.assertEqual(f["ours"]["values"], want)
        self.assertEqual(f["peer"]["label"], "Open MPI MPI_Barrier")
        model = parse_barrier_model(results["barrier.model"])
        self.assertEqual(sorted(model["tree"]), [1 << e for e in range(1, 17)])
        self.assertIn(65536, model["dissemination"])
        self.assertEqual(len(s["series"]["model"]["tree"]), 16)

    def test_frame_against_its_floor_and_icet_missing(self):
        s = Frame(QuickContext()).section(recorded(), "raw")
        names = [(f["name"], f["peer"]["label"] if "peer" in f else None) for f in s["figures"]]
        self.assertIn(("frame 640x512 under, N = 2", "IceT 2.2"), names)
        icet = next(f for f in s["figures"] if f.get("peer", {}).get("label") == "IceT 2.2")
        self.assertIn("not built", icet["peer"]["missing"])  # no icet_peer in the recorded build
        self.assertEqual(len(s["series"]["frame"]), 1)  # N = 4 was not recorded


class Report(unittest.TestCase):
    def report(self, ctx=None):
        ctx = ctx or QuickContext()
        results = recorded()
        sections = [a(ctx).section(results, "raw") for a in (PingPong, Barrier, Frame)]
        for s in sections:
            s["plots_written"] = []
        return {"command": "bench/report --quick", "date": "recorded", "mode": "quick",
                "machine": {"cpu": "AMD EPYC", "cores": 2, "kernel": "6.18", "os": "Debian 12",
                            "transport": "shm", "binding": "cores 0 and 1", "commit": "abc"},
                "sections": sections}

    def test_every_section_and_the_honesty_marks(self):
        md = report_markdown(self.report(QuickContext(mpi=False)))
        for title in ("## Ping-pong on shared memory", "## Barrier and routing-record exchange", "## End-to-end frame"):
            self.assertIn(title, md)
        self.assertIn("(oversubscribed)", md)
        self.assertIn("missing: not installed (test)", md)
        self.assertIn("- [c1] `", md)  # commands are listed

    def test_compare_marks_what_moved(self):
        old = self.report()
        new = json.loads(json.dumps(old))
        for f in new["sections"][0]["figures"]:  # the one measurement each 8 B row shows
            if f["name"] == "8 B half round trip":
                f["ours"]["values"] = [v + 10 for v in f["ours"]["values"]]
        rows, moved = compare(old, new, "old.json")
        text = "\n".join(rows)
        self.assertGreaterEqual(moved, 1)
        self.assertIn("**moved: worse**", text)  # latency up 10 us, far beyond its spread
        self.assertIn("within spread", text)

class RelayArea(unittest.TestCase):
    """The relay's figures from recorded relay_codecs and relay_viewers runs."""

    def test_frame_rate_with_viewers_against_none(self):
        results = recorded()
        s = Relay(QuickContext()).section(results, "raw")
        doc = first_json(results["relay.viewers"].output, "relay_viewers")
        fps = {row["viewers"]: row["fps"] for row in doc["results"]}
        one = next(f for f in s["figures"] if "frame rate with 1 viewer" in f["name"])
        self.assertEqual(one["ours"]["values"], fps[1])
        self.assertEqual(one["peer"]["values"], fps[0])
        self.assertTrue(one.get("oversubscribed"))  # 4 ranks on the recorded run's 2 cores

    def test_codecs_one_value_a_launch_with_bytes_and_psnr(self):
        s = Relay(QuickContext()).section(recorded(), "raw")
        png = next(f for f in s["figures"] if f["name"] == "512x512 volume, png: encode")
        self.assertIn("exact", png["note"])
        jpeg = next(f for f in s["figures"] if f["name"] == "512x512 volume, jpeg q80: encode")
        self.assertEqual(len(jpeg["ours"]["values"]), 2)
        self.assertIn("PSNR", jpeg["note"])
        self.assertIn("KiB a frame", jpeg["note"])


if __name__ == "__main__":
    unittest.main()
