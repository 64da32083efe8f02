"""People's names as the protocol compares them: one person, one name, however it is typed.

Two spellings name the same person when their ``name_key`` is equal: Unicode NFKC
(full-width letters, ligatures and compatibility forms become their plain letters),
invisible format characters (zero-width space and joiners, soft hyphen, direction marks)
dropped, case folded, whitespace collapsed, and each letter that looks like a Latin one
(Cyrillic ``а``, Greek ``ο``, ...) replaced by that Latin letter, after the Unicode
confusables table that ``confusable_homoglyphs`` ships. So ``dr_lee``, ``DR_LEE``,
``dr_\u200blee`` (a zero-width space) and ``dr_lее`` (Cyrillic e) are one person.

A reviewer's name in the roster is stricter (``checked_name``): no control or invisible
character at all, no mix of scripts in which a letter poses as another script's letter,
at most ``MAX_NAME_LENGTH`` characters.
"""

from __future__ import annotations

import functools
import unicodedata

from annotations.errors import BadInputError

MAX_NAME_LENGTH = 64


def name_key(name: str | None) -> str:
    """The form two names are compared in (see the module docstring); "" for no name."""
    if not name:
        return ""
    text = unicodedata.normalize("NFKC", str(name))
    text = "".join(character for character in text if unicodedata.category(character) != "Cf")
    text = " ".join(text.casefold().split())
    return "".join(_latin_look_alike(character) for character in text)


def same_person(left: str | None, right: str | None) -> bool:
    """Whether two names (both given) name one person."""
    left_key, right_key = name_key(left), name_key(right)
    return bool(left_key) and left_key == right_key


def checked_name(name: str, where: str = "name") -> str:
    """A roster name as it will be stored (NFKC, single spaces), or BadInputError saying why not."""
    from confusable_homoglyphs import confusables

    normalized = unicodedata.normalize("NFKC", str(name or ""))
    for character in normalized:
        if unicodedata.category(character) in ("Cc", "Cf", "Co", "Cn", "Zl", "Zp"):
            raise BadInputError(
                f"the name holds an invisible or control character U+{ord(character):04X}; type it plainly", where
            )
    text = " ".join(normalized.split())
    if not text:
        raise BadInputError("a reviewer needs a name", where)
    if len(text) > MAX_NAME_LENGTH:
        raise BadInputError(f"a name has at most {MAX_NAME_LENGTH} characters, this one {len(text)}", where)
    if confusables.is_dangerous(text):
        raise BadInputError(
            f"the name {text!r} mixes scripts with letters that look alike (e.g. a Cyrillic letter in a Latin name); "
            "type it in one script",
            where,
        )
    return text


@functools.lru_cache(maxsize=4096)
def _latin_look_alike(character: str) -> str:
    if character.isascii():
        return character
    from confusable_homoglyphs import confusables

    for found in confusables.is_confusable(character, greedy=True) or ():
        for glyph in found["homoglyphs"]:
            target = glyph["c"]
            if len(target) == 1 and target.isascii() and target.isalnum():
                return target.casefold()
    return character
