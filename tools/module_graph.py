#!/usr/bin/env python3
"""Prints drape's module graph: each top-level module of src/ with its job (the first line
of its doc comment) and the modules it imports, then any import cycle between files.
The same rules as tests/structure.rs. Usage: tools/module_graph.py [SRC_DIR]"""
import os, re, sys

src = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), '..', 'src')
src = os.path.abspath(src)

def files():
    for d, _, fs in os.walk(src):
        for f in fs:
            if f.endswith('.rs') and not os.path.join(d, f).startswith(os.path.join(src, 'bin')):
                yield os.path.join(d, f)

def module_of(f):
    parts = os.path.relpath(f, src)[:-3].split(os.sep)
    if parts[-1] in ('mod', 'lib'):
        parts.pop()
    return parts

def file_of(path):
    for n in range(len(path), 0, -1):
        base = os.path.join(src, *path[:n])
        for c in (base + '.rs', os.path.join(base, 'mod.rs')):
            if os.path.isfile(c):
                return c
    return None

def code(text):
    text = text.split('#[cfg(test)]\nmod tests')[0]
    return '\n'.join(l.split('//')[0] for l in text.split('\n'))

def imports(f):
    text = code(open(f, encoding='utf-8').read())
    mod = module_of(f)
    out = []
    for m in re.finditer(r'(?<![\w])(crate|super)((?:::\w+)*)(::\{([^}]*)\})?', text):
        base = [] if m.group(1) == 'crate' else mod[:-1]
        base = base + [p for p in m.group(2).split('::') if p]
        if m.group(4) is not None:
            for item in m.group(4).split(','):
                segs = [s.strip() for s in item.strip().split('::') if s.strip() not in ('', 'self', '*') and '{' not in s]
                out.append(base + segs)
        else:
            out.append(base)
    return out

graph = {}
for f in files():
    graph[f] = {t for p in imports(f) for t in [file_of(p)] if t and t != f}

def job(f):
    for l in open(f, encoding='utf-8'):
        if l.startswith('//!'):
            return l[3:].strip()
    return ''

top = lambda f: (module_of(f) or [''])[0]
mods = {}
for f, ts in graph.items():
    if top(f):
        mods.setdefault(top(f), set()).update(top(t) for t in ts if top(t) and top(t) != top(f))
for m in sorted(mods):
    f = file_of([m])
    print(f'{m:<10} {job(f)[:88]}')
    print(f'{"":<10} imports: {", ".join(sorted(mods[m])) or "-"}')

def cycle(g):
    state, stack = {}, []
    def visit(n):
        if state.get(n) == 2: return None
        if state.get(n) == 1: return stack[stack.index(n):] + [n]
        state[n] = 1; stack.append(n)
        for m in sorted(g.get(n, ())):
            c = visit(m)
            if c: return c
        stack.pop(); state[n] = 2
        return None
    for n in sorted(g):
        c = visit(n)
        if c: return c
    return None

rel = lambda f: os.path.relpath(f, src)
fc = cycle(graph)
mc = cycle(mods)
print('file cycle:', ' -> '.join(map(rel, fc)) if fc else 'none')
print('module cycle:', ' -> '.join(mc) if mc else 'none')
