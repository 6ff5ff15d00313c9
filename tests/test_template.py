import numpy as np
import pytest

from facetex.errors import FacetexError
from facetex.template import Line, Template, format_tem, parse_tem, read_tem, write_tem

GOOD = "3\n1.5\t2.0\n3.0\t4.25\n5\t6\n2\n0\n2\n0 1\n1\n3\n0 1 2\n"


def test_parse_small_template():
    t = parse_tem(GOOD)
    assert t.points.tolist() == [[1.5, 2.0], [3.0, 4.25], [5.0, 6.0]]
    assert t.lines == (Line((0, 1), False), Line((0, 1, 2), True))


def test_format_then_parse_roundtrip():
    t = Template(np.array([[0.1, 1e-3], [1234.5678, 99.0]]), (Line((0, 1), True),))
    t2 = parse_tem(format_tem(t))
    assert np.array_equal(t.points, t2.points)
    assert t2.lines == t.lines
    assert "e" not in format_tem(t).lower()  # never scientific notation


def test_trailing_lines_tolerated():
    t = parse_tem(GOOD + "189\nsome names\n")
    assert t.n_points == 3 and len(t.lines) == 2


def test_points_only_template():
    t = parse_tem("2\n1 2\n3 4\n")
    assert t.n_points == 2 and t.lines == ()


@pytest.mark.parametrize("text, fragment", [
    ("", "ends too early"),
    ("abc\n", "number of points"),
    ("3\n1 2\n3 4\n", "ends too early"),
    ("2\n1 2\n3 x\n", "not numeric"),
    ("2\n1 2\nnan 4\n", "NaN or infinite"),
    ("2\n1 2\n3 inf\n", "NaN or infinite"),
    ("2\n1 2\n3 4\n1\n0\n2\n0 5\n", "refers to point 5"),
    ("2\n1 2\n3 4\n1\n0\n3\n0 1\n", "ends too early"),
    ("2\n1 2\n3 4\n2\n0\n2\n0 1\n", "ends too early"),
])
def test_malformed_templates_are_one_line_errors(text, fragment):
    with pytest.raises(FacetexError) as err:
        parse_tem(text, "face.tem")
    msg = str(err.value)
    assert msg.startswith("face.tem: ") and fragment in msg and "\n" not in msg


def test_missing_file(tmp_path):
    with pytest.raises(FacetexError, match="template not found"):
        read_tem(tmp_path / "nope.tem")


def test_subset_renumbers_lines():
    t = parse_tem("4\n0 0\n1 1\n2 2\n3 3\n1\n0\n4\n0 3 1 2\n")
    s = t.subset([0, 1, 2])
    assert s.n_points == 3 and s.lines[0].indices == (0, 1, 2)


def test_london_roundtrip_is_byte_exact(london, tmp_path):
    files = sorted(london.glob("*.tem"))
    assert len(files) == 102
    for f in files:
        t = read_tem(f)
        assert t.n_points == 189 and len(t.lines) == 44
        out = tmp_path / f.name
        write_tem(out, t)
        assert out.read_bytes() == f.read_bytes(), f.name
