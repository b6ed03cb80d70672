"""The check of the prose of benchmarks/README.md's generated sections.

A section's "What it means" (outside its generated blocks) is checked, not generated: every
number in it must be one of the generated blocks' numbers (a table row's, or a key sentence's)
about a method its sentence names (where it names none, its paragraph; where that names none,
any), at the prose's precision and of its kind -- ``1.13x`` is a gain of 1.1300 or 1.1349,
``[1.01, 1.27]`` the interval after a gain, ``p 0.035`` a p-value, ``0.227`` a value of 0.2273,
``5`` (seeds) a whole number 5 -- or lie in a phrase the section's spec gives as a setting, or
in a phrase quoted from another section whose text holds that number.
:func:`prose_problems` lists the numbers that are none of these.

What it cannot catch: an edit to another number that a generated row of a method the sentence
names holds (``1.12x`` to ``1.11x`` where the same method has a 1.11x gain in another table of
the section); a sentence that names its methods keeps that chance small.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from readme_blocks import Block, begin, end, section_text

NUMBER = r"\d+(?:\.\d+)?"
#: a number (or a range ``a-b``), with ``x`` when it is a gain; not a part of a name (V1_01,
#: table_results6, seed-0) or of a longer number
TOKEN = re.compile(rf"(?<![\w.\-])({NUMBER})(?:\s?(?:-|–)\s?({NUMBER}))?(x|×)?(?![\w])")


@dataclass(frozen=True)
class Number:
    """A number of a text: ``kind`` is ``gain`` (``1.13x``), ``ci`` (a bound of the interval
    in brackets right after a gain), ``p`` (after ``p`` or ``Holm``) or ``value``."""

    text: str
    kind: str
    start: int

    @property
    def decimals(self) -> int:
        return len(self.text.partition(".")[2])

    @property
    def shown(self) -> str:
        return self.text + ("x" if self.kind == "gain" else "")


#: what makes a number a p-value: ``p 0.035``, ``Holm 0.18``
P_BEFORE = re.compile(r"(?:\bp|\bHolm) $")
#: the interval after a gain: ``1.13x [1.01, 1.27]``
AFTER_GAIN = re.compile(r"\s?\[[^\]]*\]")


def numbers(text: str) -> list[Number]:
    """The numbers of ``text``, a range giving both ends."""
    out = []
    intervals: list[tuple[int, int]] = []
    for m in TOKEN.finditer(text):
        kind = "gain" if m.group(3) else "value"
        if any(a <= m.start() < b for a, b in intervals):
            kind = "ci"
        elif P_BEFORE.search(text, max(0, m.start() - 6), m.start()):
            kind = "p"
        out.append(Number(m.group(1), kind, m.start(1)))
        if m.group(2):
            out.append(Number(m.group(2), kind, m.start(2)))
        after = AFTER_GAIN.match(text, m.end()) if kind == "gain" else None
        if after:
            intervals.append((after.start(), after.end()))
    return out


#: a row of a generated table: its first cell names the method (marks and notes stripped)
ROW_NAME = re.compile(r"^\|\s*[*_]*([^\s|*_†‡§]+)")


def _quotable(text: str) -> set[tuple[str, int, str]]:
    """What the numbers of ``text`` can be quoted as: (kind, decimals, text) at each precision
    up to their own -- but a whole value only as the whole number it is (``5`` seeds is not
    ``5.4``; a gain of 15.16x is ``15x``)."""
    out = set()
    for n in numbers(text):
        value = float(n.text)
        for d in range(n.decimals + 1):
            if d == 0 and n.decimals and n.kind != "gain":
                continue
            out.add((n.kind, d, f"{value:.{d}f}"))
    return out


def mentioned(text: str, names: set[str], aliases: dict[str, str]) -> set[str]:
    """The method names of ``names`` (and of ``aliases``' phrases) that ``text`` mentions, case
    and hyphens aside (``mean pose`` is mean-pose, ``concatenation`` concat)."""
    flat = text.lower().replace("-", " ")
    found = {n for n in names if re.search(r"(?<![\w])" + re.escape(n.lower().replace("-", " ")), flat)}
    return found | {name for phrase, name in aliases.items() if phrase.lower().replace("-", " ") in flat}


def pool(generated: str, names: set[str]) -> dict[str, set[tuple[str, int, str]]]:
    """The numbers of the generated tables' rows and key sentences, by the method they are
    about (key ``""``: all of them): a table row's by the method its first cell names, a key
    sentence's ``; ``-separated parts (after its head, up to its first ``: ``) and its head by
    the methods each names (a part that names none: the head's). Captions are left out: their
    numbers are the method's ("95% t-interval"), not results."""
    out: dict[str, set[tuple[str, int, str]]] = {"": set()}
    for line in generated.splitlines():
        if line.startswith("|"):
            match = ROW_NAME.match(line)
            keys = {match.group(1)} if match else set()
            keys |= {k.split("@")[0] for k in keys}
            parts = [(keys, re.sub(r"[*_]", " ", line))]  # **best**, _worst_
        elif line.startswith("- "):
            head, _, rest = line.partition(": ")
            subject = mentioned(head, names, {})
            parts = [(mentioned(part, names, {}) or subject, part) for part in (rest or head).split("; ")]
            parts.append((subject, head))
        else:
            continue
        for keys, text in parts:
            found = _quotable(text)
            out[""] |= found
            for key in keys:
                out.setdefault(key, set()).update(found)
    return out


@dataclass(frozen=True)
class Prose:
    """The check of one section's "What it means": the generated blocks that account for its
    numbers; what else names a method there (``aliases``: phrase -> method); phrases whose
    numbers are settings, counts or the protocol, not results (``given``); and phrases quoted
    from another section (its heading's start), whose numbers that section's text must hold."""

    section: str
    blocks: tuple[str, ...]
    aliases: dict[str, str] = field(default_factory=dict)
    given: tuple[str, ...] = ()
    quotes: tuple[tuple[str, str], ...] = ()


MEANING = "### What it means"


def paragraphs(section: str, blocks: tuple[Block, ...]) -> list[str]:
    """The section's "What it means" without its generated blocks, as paragraphs and list
    items, each on one line (numbered-list markers dropped)."""
    text = section[section.index(MEANING) + len(MEANING) :] if MEANING in section else ""
    for block in blocks:
        for pending in (False, True):
            b = begin(block.name, block.records, pending)
            if b in text:
                text = (
                    text[: text.index(b)]
                    + "\n\n"
                    + text[text.index(end(block.name)) + len(end(block.name)) :]
                )
    items = re.split(r"\n\s*\n|\n(?=\s*(?:-|\d+\.) )", text)
    out = [re.sub(r"\s+", " ", re.sub(r"^\s*(?:-|\d+\.) ", "", item)).strip() for item in items]
    return [p for p in out if p]


#: a sentence ends at . ! or ? before a capital (or bold) start
SENTENCE = re.compile(r"(?<=[.!?])\s+(?=[A-Z*])")


def prose_problems(
    readme: str, prose: Prose, blocks: tuple[Block, ...], generated: str, names: set[str]
) -> list[str]:
    """Why the numbers of ``prose``'s section are not the generated ones (none: they are).

    ``generated``: the text of the section's generated blocks; ``names``: the methods of their
    records. A number must be one of the generated numbers about a method its sentence names
    (or, where the sentence names none, its paragraph; where that names none, any), at the
    number's precision and of its kind (a gain, ``1.13x``, or a value)."""
    known = pool(generated, names)
    problems = []
    texts = paragraphs(section_text(readme, prose.section), blocks)
    joined = " ".join(texts)
    for phrase in prose.given:
        if phrase not in joined:
            problems.append(f"{prose.section}: the given phrase '{phrase}' is not in its prose")
    for phrase, source in prose.quotes:
        if phrase not in joined:
            problems.append(f"{prose.section}: the quoted phrase '{phrase}' is not in its prose")
            continue
        there = _quotable(re.sub(r"[*_]", " ", section_text(readme, source)))
        for n in numbers(phrase):
            if (n.kind, n.decimals, n.text) not in there:
                problems.append(f"{prose.section}: '{n.text}' of '{phrase}' is not in section {source}")
    for text in texts:
        covered = [False] * len(text)
        for phrase in prose.given + tuple(q for q, _ in prose.quotes):
            at = text.find(phrase)
            while at >= 0:
                covered[at : at + len(phrase)] = [True] * len(phrase)
                at = text.find(phrase, at + 1)
        # code spans and link targets are commands and paths, not results
        blank = re.sub(r"`[^`]*`|\]\([^)]*\)", lambda m: " " * len(m.group(0)), text)
        starts = [0] + [m.end() for m in SENTENCE.finditer(text)]
        in_paragraph = mentioned(text, names, prose.aliases)
        for n in numbers(blank):
            if covered[n.start]:
                continue
            begin_at = max(s for s in starts if s <= n.start)
            stop = min([s for s in starts if s > n.start] + [len(text)])
            keys = mentioned(text[begin_at:stop], names, prose.aliases) or in_paragraph or {""}
            if any((n.kind, n.decimals, n.text) in known.get(k, ()) for k in keys):
                continue
            around = text[max(0, n.start - 50) : n.start + 30]
            about = "any method" if keys == {""} else ", ".join(sorted(keys))
            problems.append(
                f"{prose.section}: {n.shown} in '...{around}...' is no generated "
                f"number about {about} (blocks: {', '.join(prose.blocks)}), nor in a given phrase"
            )
    return problems
