"""errors: the repeat finder behind the 'given twice' messages."""

from pysph2d.errors import first_repeat


def test_first_repeat_names_the_repeating_entry_and_the_one_it_repeats():
    assert first_repeat(["a", "b", "c"]) is None and first_repeat([]) is None
    assert first_repeat(["a", "b", "a", "b"]) == (2, 0)
    assert first_repeat(["x", "y", "y", "x"]) == (2, 1)
