#!/usr/bin/python3
"""No function body over 80 lines in src/**/*.cpp and apps/**/*.cpp (tests and bench excluded).

A function's length runs from the line of the opening brace of its body to the line of its closing
brace, both counted. Free functions, member functions (defined in or out of their class),
constructors (their initialiser lists are part of the signature), operators and lambdas at namespace
scope count; a lambda or local class inside a function counts towards that function.

Functions not cut yet are named in ALLOWED below, each with a one-line reason. The list only
shrinks: an entry whose function is gone or now fits in the limit fails the check too, so that it is
removed in the same change.

    /usr/bin/python3 tests/function_length.py [--source DIR] [--limit N] [--list]

--list prints every function with its length, longest first, and always succeeds.
"""
import argparse
import pathlib
import re
import sys

LIMIT = 80

# "path:qualified name" -> why it is still long. Remove an entry when its function is cut.
ALLOWED = {
}


def strip_code(text):
    """The text with comments, string and character literals and preprocessor lines blanked
    (newlines kept, so that offsets map to the same lines)."""
    out = []
    i, n = 0, len(text)
    line_start = True
    while i < n:
        c = text[i]
        if line_start and c in ' \t':
            out.append(c)
            i += 1
            continue
        if line_start and c == '#':
            # A preprocessor line, with its continuations.
            j = i
            while j < n:
                k = text.find('\n', j)
                if k < 0:
                    k = n
                if k > 0 and text[k - 1] == '\\':
                    j = k + 1
                    continue
                break
            out.append(re.sub(r'[^\n]', ' ', text[i:k]))
            i = k
            continue
        line_start = False
        if c == '\n':
            line_start = True
            out.append(c)
            i += 1
        elif text.startswith('//', i):
            k = text.find('\n', i)
            k = n if k < 0 else k
            out.append(' ' * (k - i))
            i = k
        elif text.startswith('/*', i):
            k = text.find('*/', i + 2)
            k = n if k < 0 else k + 2
            out.append(re.sub(r'[^\n]', ' ', text[i:k]))
            i = k
        elif c == 'R' and text.startswith('"', i + 1) and not (i > 0 and (text[i - 1].isalnum() or text[i - 1] == '_')):
            m = re.match(r'R"([^(\s]*)\(', text[i:])
            if not m:
                out.append(c)
                i += 1
                continue
            end = text.find(')' + m.group(1) + '"', i + m.end())
            k = n if end < 0 else end + len(m.group(1)) + 2
            out.append('""' + re.sub(r'[^\n]', ' ', text[i + 2:k]))
            i = k
        elif c in '"\'':
            if c == '\'' and i > 0 and text[i - 1].isalnum():
                # A digit separator (1'000'000).
                out.append(' ')
                i += 1
                continue
            j = i + 1
            while j < n and text[j] != c:
                j += 2 if text[j] == '\\' else 1
            k = min(j + 1, n)
            out.append(c + re.sub(r'[^\n]', ' ', text[i + 1:k - 1]) + c)
            i = k
        else:
            out.append(c)
            i += 1
    return ''.join(out)


def matching_brace(code, open_at):
    depth = 0
    for k in range(open_at, len(code)):
        if code[k] == '{':
            depth += 1
        elif code[k] == '}':
            depth -= 1
            if depth == 0:
                return k
    return len(code) - 1


def without_templates(header):
    """The header without template<...> heads and with operator names made plain identifiers."""
    header = re.sub(r'\boperator\s*(\(\s*\)|\[\s*\]|[^\s(]+)', 'operator_', header)
    while True:
        m = re.search(r'\btemplate\s*<', header)
        if not m:
            return header
        depth, k = 0, m.end() - 1
        while k < len(header):
            if header[k] == '<':
                depth += 1
            elif header[k] == '>':
                depth -= 1
                if depth == 0:
                    break
            k += 1
        header = header[:m.start()] + ' ' + header[k + 1:]


def top_level(header):
    """The header with everything inside (), [] and <> after an identifier blanked."""
    out, depth = [], 0
    for c in header:
        if c in '([':
            depth += 1
            out.append(c if depth == 1 else ' ')
        elif c in ')]':
            depth -= 1
            out.append(c if depth == 0 else ' ')
        else:
            out.append(c if depth == 0 else ' ')
    return ''.join(out)


def function_name(header):
    """The (qualified) name before the parameter list, or None when the header is no function."""
    plain = without_templates(header)
    flat = top_level(plain)
    if '(' not in flat:
        return None
    before = flat[:flat.index('(')]
    if '=' in before:
        # A variable initialised with a lambda at namespace scope: `auto f = [](...) {`.
        m = re.search(r'([A-Za-z_]\w*)\s*=\s*\[', flat)
        return m.group(1) if m else None
    m = re.search(r'(~?\s*[A-Za-z_][\w:~]*)\s*$', before)
    if not m:
        return None
    name = re.sub(r'\s+', '', m.group(1))
    if name in ('if', 'for', 'while', 'switch', 'catch', 'return', 'sizeof', 'decltype', 'alignas'):
        return None
    return name


def scan(code, begin, end, scope, found):
    """Finds the functions between begin and end (a namespace or class body) into found."""
    stmt = begin
    k = begin
    while k < end:
        c = code[k]
        if c in ';':
            stmt = k + 1
        elif c == '}':
            stmt = k + 1
        elif c == ':' and code[k - 1:k + 1] != '::' and code[k:k + 2] != '::' and re.search(
                r'\b(public|private|protected)\s*$', code[stmt:k]):
            stmt = k + 1
        elif c == '{':
            header = code[stmt:k]
            close = matching_brace(code, k)
            words = top_level(without_templates(header))
            if re.search(r'\bnamespace\b', words) or re.match(r'\s*extern\s*"C"\s*$', header):
                scan(code, k + 1, close, scope, found)
                stmt = k = close + 1
                continue
            if re.search(r'\benum\b', words):
                k = close + 1
                continue
            if re.search(r'\b(class|struct|union)\b', words) and '(' not in words:
                m = re.search(r'\b(?:class|struct|union)\s+(?:\[\[[^\]]*\]\]\s*)?([A-Za-z_]\w*)', words)
                scan(code, k + 1, close, scope + [m.group(1) if m else '<anonymous>'], found)
                k = close + 1
                continue
            name = function_name(header)
            if name is None:
                # A brace initialiser (of a variable or a member).
                k = close + 1
                continue
            flat = top_level(without_templates(header))
            after = flat[flat.index(')', flat.index('(')) + 1:]  # after the parameter list
            if re.search(r'(?<!:):(?!:)', after) and re.search(r'[\w>]\s*$', header):
                # A member's brace initialiser inside a constructor's initialiser list.
                k = close + 1
                continue
            qualified = '::'.join(scope + [name])
            found.append((qualified, code.count('\n', 0, k) + 1, code.count('\n', 0, close) + 1))
            stmt = k = close + 1
            continue
        k += 1


def functions_in(text):
    """(qualified name, first line, last line) of every function body in C++ source text."""
    code = strip_code(text)
    found = []
    scan(code, 0, len(code), [], found)
    return found


def functions(path):
    return functions_in(path.read_text(encoding='utf-8'))


# The parser's own check, run first: what it must find in a source with the awkward cases.
SAMPLE = r'''#include <x>
#define BRACES { {
namespace a::b {
namespace {
constexpr int table[] = {1, 2, 3};
struct Local {
  int member{0};
  Local(int x, int y)
      : member{x + y}, other_(y) {
    use("}");
  }
  int get() const noexcept { return member; }
 private:
  int other_;
};
}  // namespace
template <class T>
auto sum(const std::vector<T>& v,
         T start) -> T {
  auto add = [&](T x) {
    start += x;  // '{' in a comment
  };
  for (const T& x : v) add(x);
  return start;
}
Thing::Thing(const Options& o) : impl_(std::make_unique<Impl>()), n_{o.n} {
  const char* s = R"(text { with } braces)";
}
bool operator==(const A& x, const A& y) { return x.v == y.v; }
enum class Colour { red, green };
}  // namespace a::b
'''
SAMPLE_EXPECTED = [('Local::Local', 9, 11), ('Local::get', 12, 12), ('sum', 19, 25), ('Thing::Thing', 26, 28),
                   ('operator_', 29, 29)]


def self_check():
    found = functions_in(SAMPLE)
    if found != SAMPLE_EXPECTED:
        print(f'FAIL the parser finds {found} in its sample, expected {SAMPLE_EXPECTED}')
        return False
    return True


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--source', default=str(pathlib.Path(__file__).resolve().parent.parent),
                        help='the checkout to check (default: this script\'s)')
    parser.add_argument('--limit', type=int, default=LIMIT, help=f'longest body allowed, in lines (default {LIMIT})')
    parser.add_argument('--list', action='store_true',
                        help='print every function with its length, longest first, and succeed')
    args = parser.parse_args()
    if not self_check():
        return 1
    root = pathlib.Path(args.source)
    files = sorted(p for d in ('src', 'apps') for p in (root / d).rglob('*.cpp'))
    if not files:
        print(f'no sources under {root}/src or {root}/apps')
        return 1
    lengths = {}
    rows = []
    for path in files:
        rel = path.relative_to(root).as_posix()
        for name, first, last in functions(path):
            key = f'{rel}:{name}'
            length = last - first + 1
            lengths[key] = max(length, lengths.get(key, 0))
            rows.append((length, key, first))
    if args.list:
        for length, key, first in sorted(rows, reverse=True):
            print(f'{length:5d}  {key}  (line {first})')
        return 0
    failures = []
    for length, key, first in sorted(rows, reverse=True):
        if length > args.limit and key not in ALLOWED:
            failures.append(f'{key} (line {first}): {length} lines, over {args.limit}')
    for key in sorted(ALLOWED):
        if key not in lengths:
            failures.append(f'allowlist entry {key}: no such function any more; remove the entry')
        elif lengths[key] <= args.limit:
            failures.append(f'allowlist entry {key}: {lengths[key]} lines, within the limit now; remove the entry')
    allowed = sum(1 for key in ALLOWED if lengths.get(key, 0) > args.limit)
    print(f'{len(rows)} functions in {len(files)} files, {allowed} allowed over {args.limit} lines')
    for line in failures:
        print('FAIL ' + line)
    return 1 if failures else 0


if __name__ == '__main__':
    sys.exit(main())
