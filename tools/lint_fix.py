#!/usr/bin/env python3
"""
Reformat docstrings to what ament_pep257 and ament_flake8 (with flake8-docstrings) accept.

Layout only, never meaning: the summary goes on the line after the opening quotes (pep257's
'ament' convention requires D213), a summary paragraph of several lines is joined into one line
(D205), or, when that is longer than 99 characters, split after its first sentence or at a
top-level ``:`` / ``;`` / parenthesis; it gets a final period (D400); the closing quotes go on a
line of their own (D209), and a docstring that fits on one line stays one line (D200).  With
``--report FILE`` (the output of ``ament_pep257``), functions that it reports as not imperative
(D401) and whose summary begins with *The*, *A* or *An* get *Return the* / *a* / *an*.  The
examples and every paragraph after the summary are left as they are.  What it cannot do is
printed as ``path:line: reason`` for a person to fix.

Usage: ``python tools/lint_fix.py [--report pep257.txt] FILE_OR_DIR...``
"""
import argparse
import ast
import os
import re
import sys
import textwrap

MAX = 99
OPEN = re.compile(r'^([rRuU]?)("""|\'\'\')')
SENTENCE_END = re.compile(r'\.\s+(?=[A-Z`(*\'"])')


def python_files(paths):
    for path in paths:
        if os.path.isdir(path):
            for directory, dirs, files in os.walk(path):
                dirs[:] = sorted(d for d in dirs if not d.startswith(('.', '_')))
                for name in sorted(files):
                    if name.endswith('.py'):
                        yield os.path.join(directory, name)
        else:
            yield path


def docstring_nodes(tree):
    kinds = (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)
    for node in ast.walk(tree):
        if isinstance(node, kinds) and node.body:
            first = node.body[0]
            if (isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
                    and isinstance(first.value.value, str)):
                yield node, first.value


def top_level_breaks(text):
    """Positions of ``: ``, ``; `` and `` (`` outside parentheses and double backquotes."""
    depth, code, found = 0, False, []
    i = 0
    while i < len(text):
        if text.startswith('``', i):
            code = not code
            i += 2
            continue
        char = text[i]
        if not code:
            if char == '(':
                if depth == 0 and i > 0 and text[i - 1] == ' ':
                    found.append((i - 1, 'paren'))
                depth += 1
            elif char == ')':
                depth = max(0, depth - 1)
            elif depth == 0 and char in ':;,' and text[i + 1:i + 2] == ' ':
                found.append((i, char))
        i += 1
    return found


def capitalized(text):
    return text[0].upper() + text[1:] if text and text[0].islower() else text


def split_summary(joined, width):
    """(summary, description) with ``len(summary) <= width``, or None."""
    match = SENTENCE_END.search(joined)
    if match and match.start() + 1 <= width:
        return joined[:match.start() + 1], joined[match.end():]
    breaks = top_level_breaks(joined)
    strong = [(position, kind) for position, kind in breaks if kind != ',']
    commas = [(position, kind) for position, kind in breaks if kind == ',' and position >= 25]
    for position, kind in list(reversed(strong)) + list(reversed(commas)):
        if position + 1 > width or position < 15:
            continue
        head = joined[:position].rstrip(' ,')
        tail = joined[position + 1:].strip()
        if kind == 'paren':
            if not (joined.endswith(').') or joined.endswith(')')):
                continue
            inner = joined[position + 2:].rstrip('.')
            if not inner.endswith(')') or inner[:-1].count('(') != inner[:-1].count(')'):
                continue
            tail = inner[:-1].strip() + '.'
        return head + '.', capitalized(tail)
    return None


def imperative(summary, name):
    match = re.match(r'(The|A|An|True) ', summary)
    if not match:
        return None
    if match.group(1) == 'True':
        return 'Return ' + summary
    verb = 'Check that ' if name.startswith('test') else 'Return '
    return verb + summary[0].lower() + summary[1:]


def fix_docstring(raw, indent, d401, problems, where, name=''):
    match = OPEN.match(raw)
    if not match:
        return raw
    prefix, quote = match.groups()
    content = raw[len(prefix) + 3:-3]
    if '\\' in content and not prefix.lower().startswith('r'):
        problems.append(f'{where}: backslash in a non-raw docstring (D301)')
    lines = content.split('\n')
    if lines[0].strip():
        body = [lines[0].strip()] + [line.rstrip() for line in lines[1:]]
    else:
        body = [line.rstrip() for line in lines[1:]]
    while body and not body[-1].strip():
        body.pop()
    while body and not body[0].strip():
        body.pop(0)
    if not body:
        return raw
    end = next((i for i, line in enumerate(body) if not line.strip()), len(body))
    summary_lines = [line.strip() for line in body[:end]]
    rest = body[end:]
    if any(line.startswith(('>>>', '- ', '* ', '|', '..')) for line in summary_lines):
        problems.append(f'{where}: summary paragraph looks like a list or an example')
        return raw
    joined = ' '.join(summary_lines)
    if d401:
        rewritten = imperative(joined, name)
        if rewritten is None:
            problems.append(f'{where}: not imperative (D401): {joined[:60]!r}')
        else:
            joined = rewritten
    width = MAX - len(indent)
    period = 0 if joined.endswith('.') else 1
    one_line = not rest and len(indent) + len(prefix) + 6 + period + len(joined) <= MAX
    if len(joined) > width or (not rest and not one_line):
        split = split_summary(joined, width)
        if split is None:
            problems.append(f'{where}: summary longer than a line and no place to split it')
            return raw
        joined, description = split
        wrapped = textwrap.wrap(description, width=width, break_long_words=False,
                                break_on_hyphens=False)
        rest = [''] + [indent + line for line in wrapped] + rest
    if joined[-1] in ':?!':
        problems.append(f'{where}: summary ends with {joined[-1]!r} (D400)')
    elif joined[-1] != '.':
        joined += '.'
    if not rest:
        return f'{prefix}{quote}{joined}{quote}'
    out = [f'{prefix}{quote}', indent + joined] + [line if line.strip() else ''
                                                   for line in rest] + [indent + quote]
    return '\n'.join(out)


def reported_d401(report):
    lines = set()
    if report:
        with open(report, encoding='utf-8') as stream:
            for line in stream:
                match = re.match(r'(.+?):(\d+) .*: D401:', line)
                if match:
                    lines.add((os.path.abspath(match.group(1)), int(match.group(2))))
    return lines


def fix_file(path, d401_lines, problems):
    with open(path, encoding='utf-8') as stream:
        source = stream.read()
    tree = ast.parse(source)
    lines = source.split('\n')
    edits = []
    for node, constant in docstring_nodes(tree):
        start, end = constant.lineno - 1, constant.end_lineno - 1
        first = lines[start].encode('utf-8')
        col = len(first[:constant.col_offset].decode('utf-8'))
        last = lines[end].encode('utf-8')
        end_col = len(last[:constant.end_col_offset].decode('utf-8'))
        if lines[start][:col].strip() or lines[end][end_col:].strip():
            problems.append(f'{path}:{constant.lineno}: docstring shares a line with code')
            continue
        raw = '\n'.join(lines[start:end + 1])[col:]
        raw = raw[:len(raw) - (len(lines[end]) - end_col)]
        where = f'{path}:{constant.lineno}'
        starts = {constant.lineno, getattr(node, 'lineno', 1)}
        starts |= {decorator.lineno for decorator in getattr(node, 'decorator_list', [])}
        d401 = any((os.path.abspath(path), line) in d401_lines for line in starts)
        new = fix_docstring(raw, ' ' * col, d401, problems, where, getattr(node, 'name', ''))
        if new != raw:
            edits.append((start, end, lines[start][:col] + new + lines[end][end_col:]))
    for start, end, text in sorted(edits, reverse=True):
        lines[start:end + 1] = text.split('\n')
    new_source = '\n'.join(lines)
    if new_source != source:
        with open(path, 'w', encoding='utf-8') as stream:
            stream.write(new_source)
        return True
    return False


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--report', help='ament_pep257 output, for the D401 rewrites')
    parser.add_argument('paths', nargs='+')
    args = parser.parse_args(argv)
    d401_lines = reported_d401(args.report)
    problems = []
    changed = [path for path in python_files(args.paths) if fix_file(path, d401_lines, problems)]
    for problem in problems:
        print(problem)
    print(f'{len(changed)} file(s) changed, {len(problems)} left to a person', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
