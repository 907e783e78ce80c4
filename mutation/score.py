"""Mutation score per module from mutmut's results (``make mutation``, docs/mutation.md).

Reads the mutants of the functions listed in ``mutation/scope.txt`` from mutmut's result files
(``mutants/<module path>.py.meta``), the explained equivalent mutants from
``mutation/equivalent.md``, and prints one benchmark line per module:

    mutation_score_<module>: NN.N %  (killed K of N, equivalent E, survivors S, not run R)

The score is ``killed / (mutants - equivalent)``: a timeout counts as killed (the mutant made a
test hang), a mutant that survived, that no selected test reaches ("no tests") or that the
bounded run did not reach ("not checked") counts against the score.  Every surviving mutant
not explained in equivalent.md is written to ``mutation/survivors.txt``, one name a line, with
its status; the exit status is 1 when there is any.

Usage: ``python mutation/score.py [--min SCORE]`` from the repository root.
"""
import argparse
import fnmatch
import json
import os
import re
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
MUTANTS = os.path.join(ROOT, 'mutants')

# mutmut's exit codes (mutmut.stats.status_by_exit_code, 3.10), grouped for the score.
TIMEOUT_CODES = {36, -24, 24, 152, 255}
KILLED_CODES = {1, 3} | TIMEOUT_CODES             # a test failed, pytest errored, or timeout
EQUIVALENT_LINE = re.compile(r'^- `?(?P<name>[\w.ǁ]+__mutmut_\d+)`?: (?P<reason>\S.*)$')


def read_patterns(path):
    """The mutmut name patterns of ``scope.txt``: non-empty lines that are not comments."""
    with open(path, encoding='utf-8') as stream:
        return [line.strip() for line in stream
                if line.strip() and not line.lstrip().startswith('#')]


def read_equivalent(path):
    """``{mutant name: reason}`` from the ``- name: reason`` lines of equivalent.md."""
    found = {}
    with open(path, encoding='utf-8') as stream:
        for line in stream:
            match = EQUIVALENT_LINE.match(line.rstrip('\n'))
            if match:
                found[match['name']] = match['reason']
    return found


def module_of(pattern):
    """``'snake_driver.bus.xǁDynamixelBusǁread__mutmut_*'`` -> ``'snake_driver.bus'``."""
    head = pattern.split('__mutmut_')[0]
    return head.rsplit('.', 1)[0]


def load_results(module):
    """``{mutant name: exit code or None}`` of one module, empty when mutmut has not run it."""
    path = os.path.join(MUTANTS, *module.split('.')) + '.py.meta'
    for _ in range(5):          # a running mutmut rewrites the file: read again if cut short
        try:
            with open(path, encoding='utf-8') as stream:
                return json.load(stream)['exit_code_by_key']
        except FileNotFoundError:
            return {}
        except json.JSONDecodeError:
            continue
    raise SystemExit(f'{path}: not valid JSON (is mutmut still writing it?)')


def tally(results, patterns, equivalent):
    """Counts of one module's in-scope mutants, and its unexplained survivors ``[(name, status)]``."""
    counts = dict(total=0, killed=0, timeouts=0, equivalent=0, survived=0, not_run=0)
    survivors = []
    for name, code in sorted(results.items()):
        if not any(fnmatch.fnmatchcase(name, pattern) for pattern in patterns):
            continue
        counts['total'] += 1
        if code in KILLED_CODES:
            counts['killed'] += 1
            counts['timeouts'] += code in TIMEOUT_CODES
        elif name in equivalent:
            counts['equivalent'] += 1
        elif code is None:
            counts['not_run'] += 1
            survivors.append((name, 'not checked'))
        else:
            counts['survived'] += 1
            survivors.append((name, 'survived' if code == 0 else f'exit code {code}'))
    return counts, survivors


def score(counts):
    """Percentage killed among the non-equivalent mutants (100 when there are none)."""
    relevant = counts['total'] - counts['equivalent']
    return 100.0 * counts['killed'] / relevant if relevant else 100.0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--min', type=float, default=None,
                        help='exit 1 when a module scores below this percentage')
    args = parser.parse_args(argv)
    patterns = read_patterns(os.path.join(HERE, 'scope.txt'))
    equivalent = read_equivalent(os.path.join(HERE, 'equivalent.md'))
    by_module = {}
    for pattern in patterns:
        by_module.setdefault(module_of(pattern), []).append(pattern)
    all_survivors, low = [], []
    for module, module_patterns in by_module.items():
        counts, survivors = tally(load_results(module), module_patterns, equivalent)
        value = score(counts)
        short = module.rsplit('.', 1)[-1]
        print(f'mutation_score_{short}: {value:.1f} %  (killed {counts["killed"]} of '
              f'{counts["total"]}, {counts["timeouts"]} of them by timeout, equivalent {counts["equivalent"]}, survivors '
              f'{counts["survived"]}, not run {counts["not_run"]})')
        all_survivors += survivors
        if counts['total'] == 0 or (args.min is not None and value < args.min):
            low.append(short)
    with open(os.path.join(HERE, 'survivors.txt'), 'w', encoding='utf-8') as stream:
        stream.writelines(f'{name}  {status}\n' for name, status in all_survivors)
    print(f'mutation_survivors_unexplained: {len(all_survivors)} mutants '
          f'(list: mutation/survivors.txt; `.venv/bin/mutmut show NAME` shows one)')
    if low:
        print(f'below --min or not run: {", ".join(low)}', file=sys.stderr)
    return 1 if all_survivors or low else 0


if __name__ == '__main__':
    sys.exit(main())
