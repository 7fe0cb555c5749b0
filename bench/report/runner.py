"""Runs the report's steps one at a time (nothing else starts beside a timed
run), each command's output captured to a file first and read after, with
progress on the terminal: step i of n, elapsed, expected."""

import json
import os
import shlex
import subprocess
import sys
import time


class Step:
    def __init__(self, key, cmd, env=None, timeout=900, estimate=10.0, shell=False, peer=False):
        self.key = key  # unique: names the raw output file
        self.peer = peer  # a peer's run: its failure is reported, not fatal
        self.cmd = cmd
        self.env = env or {}
        self.timeout = timeout
        self.estimate = estimate  # seconds, for the progress line
        self.shell = shell

    def command_text(self):
        env = " ".join(f"{k}={shlex.quote(v)}" for k, v in sorted(self.env.items()))
        cmd = self.cmd if self.shell else " ".join(shlex.quote(c) for c in self.cmd)
        return f"{env} {cmd}".strip()


class Result:
    def __init__(self, step, status, output, seconds):
        self.step = step
        self.status = status  # exit status; None: timed out
        self.output = output
        self.seconds = seconds

    @property
    def ok(self):
        return self.status == 0

    def failure(self, raw_dir):
        if self.ok:
            return None
        what = "timed out" if self.status is None else f"exit status {self.status}"
        return f"{what}; output in {os.path.join(raw_dir, self.step.key + '.txt')}"


class Runner:
    def __init__(self, raw_dir, stream=sys.stderr):
        self.raw_dir = raw_dir
        self.stream = stream
        os.makedirs(raw_dir, exist_ok=True)

    def run_all(self, steps):
        results = {}
        total = sum(s.estimate for s in steps)
        start = time.monotonic()
        tty = self.stream.isatty()
        for i, step in enumerate(steps, 1):
            elapsed = time.monotonic() - start
            line = (f"bench.report: step {i} of {len(steps)}: {step.key} "
                    f"(elapsed {elapsed:.0f} s, expected about {total:.0f} s)")
            self.stream.write(("\r\033[K" + line) if tty else line + "\n")
            self.stream.flush()
            results[step.key] = self.run(step)
        if tty:
            self.stream.write("\n")
        return results

    def run(self, step):
        env = dict(os.environ)
        env.update(step.env)
        path = os.path.join(self.raw_dir, step.key + ".txt")
        t0 = time.monotonic()
        with open(path, "w") as out:
            out.write(f"$ {step.command_text()}\n")
            out.flush()
            try:
                status = subprocess.run(step.cmd, shell=step.shell, env=env, stdout=out,
                                        stderr=subprocess.STDOUT, timeout=step.timeout).returncode
            except subprocess.TimeoutExpired:
                status = None
            except OSError as e:
                out.write(f"bench.report: cannot run: {e}\n")
                status = 127
        with open(path) as f:
            text = f.read().split("\n", 1)[-1]  # without the command line
        return Result(step, status, text, time.monotonic() - t0)


def launches(results, keys, raw_dir, parse):
    """The documents `parse` reads from each launch's output (keys: the
    launches' step keys; those not run are skipped), the first failure (a
    run that failed or printed no report) and the command that ran."""
    docs, failed, command = [], None, None
    for key in keys:
        r = results.get(key)
        if r is None:
            continue
        command = r.step.command_text()
        doc = parse(r.output)
        if not r.ok or doc is None:
            failed = failed or r.failure(raw_dir) or "no JSON report"
            continue
        docs.append(doc)
    return docs, failed, command


def json_objects(text):
    """The JSON objects a program printed, one per line, with tw-run's rank
    prefix ("[0] ") taken off; other lines are skipped."""
    out = []
    for line in text.splitlines():
        line = line.strip()
        if line.startswith("[") and "] " in line[:8] and line[1:line.index("]")].isdigit():
            line = line[line.index("] ") + 2:]
        if line.startswith("{"):
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                pass
    return out


def first_json(text, program=None):
    for obj in json_objects(text):
        if program is None or obj.get("program") == program:
            return obj
    return None


def whole_json(text):
    """A program that prints one (multi-line) JSON document (Google Benchmark)."""
    start = text.find("{")
    if start < 0:
        return None
    try:
        return json.JSONDecoder().raw_decode(text[start:])[0]
    except json.JSONDecodeError:
        return None
