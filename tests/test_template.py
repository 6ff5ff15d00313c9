import numpy as np
import pytest

from facetex.core.errors import FacetexError
from facetex.types.template import Line, Template
from facetex.io.tem import format_tem, parse_tem, read_tem, write_tem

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


# Other labs' .tem files: WebMorph and Psychomorph users' styles.
STYLES = {
    "integers": "3\n610 432\n611 433\n612 434\n1\n0\n3\n0 1 2\n",
    "tabs and mixed precision": "3\n610.5\t432\n611.25\t433.125\n612\t434.0\n0\n",
    "CRLF": "3\r\n610 432\r\n611 433\r\n612 434\r\n1\r\n1\r\n3\r\n0 1 2\r\n",
    "bare CR": "3\r610 432\r611 433\r612 434\r0\r",
    "no final newline": "3\n610 432\n611 433\n612 434\n0",
    "trailing lines": "3\n610 432\n611 433\n612 434\n1\n0\n3\n0 1 2\n43\nsome note\n",
    "BOM": "\ufeff3\n610 432\n611 433\n612 434\n0\n",
    "points only": "3\n610 432\n611 433\n612 434\n",
    "padded": "3\n  610   432  \n611 433\n612 434\n0\n",
}


@pytest.mark.parametrize("style", list(STYLES))
def test_other_labs_tem_files_round_trip_byte_for_byte(tmp_path, style):
    from facetex.io.tem import format_tem, parse_tem

    text = STYLES[style]
    src = tmp_path / "in.tem"
    src.write_bytes(text.encode("utf-8"))
    t = read_tem(src)
    write_tem(tmp_path / "out.tem", t)
    assert (tmp_path / "out.tem").read_bytes() == src.read_bytes()
    # Move one point: only its row changes, in the file's own style.
    moved = t.points.copy()
    moved[1] += [0.5, -1]
    out = format_tem(t.with_points(moved))
    assert np.allclose(parse_tem(out).points, moved)
    before, after = text.splitlines(keepends=True), out.splitlines(keepends=True)
    assert len(before) == len(after)
    changed = [k for k, (a, b) in enumerate(zip(before, after)) if a != b]
    assert len(changed) == 1
    assert np.allclose([float(v) for v in after[changed[0]].split()[:2]], moved[1])
    assert after[changed[0]][-1:] == before[changed[0]][-1:]  # same line end


def test_absurd_point_count_is_refused_before_allocating(tmp_path):
    import resource

    p = tmp_path / "x.tem"
    p.write_text("9999999999\n1 2\n")
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(FacetexError, match="9999999999 points"):
        read_tem(p)
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 50_000  # KiB
