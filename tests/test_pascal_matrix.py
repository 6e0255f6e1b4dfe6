"""SimTwo's Matrix library for the headless host (pascal/host/simtwomatrix.pas), against values
worked out by hand or with numpy from SimTwo's definitions (its dynmatrix.pas and Utils.pas).

One small Free Pascal program runs every check and prints ``name=result`` lines: a matrix as
the host's wire text (``rows;cols;v00;v01;...``), a number as text, an exception as
``!Class: message``.
"""

from __future__ import annotations

import math
import random
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pascal.build import HOST_DIR, INSTALL_HINT

UNIT = HOST_DIR / "simtwomatrix.pas"

PROGRAM = r"""
program t;
{$mode delphi}{$H+}
uses SysUtils, simtwomatrix;

var
  fs: TFormatSettings;

procedure Show(const name: string; const M: Matrix);
begin
  WriteLn(name, '=', MatrixToWire(M));
end;

procedure Num(const name: string; v: Double);
begin
  WriteLn(name, '=', FloatToStrF(v, ffExponent, 17, 0, fs));
end;

procedure Fail(const name: string; E: Exception);
begin
  WriteLn(name, '=!', E.ClassName, ': ', E.Message);
end;

function Mat(rows, cols: LongWord; const D: array of Double): Matrix;
begin
  Result := Mzeros(rows, cols);
  ArrayToMatrix(Result, D);
end;

function ReadText(const path: string): string;
var
  F: TextFile;
begin
  AssignFile(F, path);
  Reset(F);
  ReadLn(F, Result);
  CloseFile(F);
end;

var
  A, B, C, D, E, T, P, Q, Surf, W, W2: Matrix;
  nr, nc: LongWord;
  i: Integer;
  same: Boolean;
begin
  fs := DefaultFormatSettings;
  fs.DecimalSeparator := '.';
  A := Mat(3, 2, [1, 2, 3, 4, 5, 6]);
  B := Mat(2, 3, [7, 8, 9, 10, 11, 12]);
  T := Mat(3, 3, [2, -1, 0, -1, 2, -1, 0, -1, 2]);
  P := Mat(3, 3, [0, 1, 2, 1, 0, 3, 4, -3, 8]);
  Q := Mat(2, 2, [1, 1, 1, 0]);

  // products, transposes, element-wise arithmetic
  Show('mult', Mmult(A, B));
  try Mmult(A, A); except on E: Exception do Fail('mult_bad', E); end;
  Show('tran', Mtran(A));
  C := Minc(2, 3);
  C := Mtran(C);  // the result assigned over an argument
  Show('tran_self', C);
  C := Minc(2, 2);
  C := Mmult(C, C);
  Show('mult_self', C);
  Show('add', Madd(A, A));
  Show('sub', Msub(A, Mneg(A)));
  Show('neg', Mneg(A));
  Show('addreal', MaddReal(A, 0.5));
  Show('subreal', MsubReal(A, 0.5));
  Show('multreal', MmultReal(A, -2));
  Show('elem', MelementMult(A, A));
  try Madd(A, B); except on E: Exception do Fail('add_bad', E); end;
  try Msub(A, B); except on E: Exception do Fail('sub_bad', E); end;
  try MelementMult(A, B); except on E: Exception do Fail('elem_bad', E); end;

  // inverses
  Show('inv', Minv(T));
  Show('inv_fast', Minv_fast(T));
  Show('inv_check', Mmult(T, Minv(T)));
  Show('inv_p', Minv(P));
  Show('inv_fast_p', Minv_fast(P));
  D := Mat(2, 2, [1, 2, 2, 4]);
  try Minv(D); except on E: Exception do Fail('inv_singular', E); end;
  try Minv_fast(D); except on E: Exception do Fail('inv_fast_singular', E); end;
  try Minv(A); except on E: Exception do Fail('inv_nonsquare', E); end;

  // powers
  Show('pow10', MPower(Q, 10));
  Show('pow7', MPower(Q, 7));
  Show('pow1', MPower(T, 1));
  Show('pow_neg2', MPower(T, -2));
  try MPower(T, 0); except on E: Exception do Fail('pow0', E); end;
  try MPower(A, 2); except on E: Exception do Fail('pow_nonsquare', E); end;

  // crops and stamps
  C := Minc(4, 5);
  Show('crop', MCrop(C, 1, 2, 2, 4));
  Show('onecol', MOneCol(C, 3));
  Show('onerow', MOneRow(C, 2));
  try MCrop(C, 0, 0, 4, 1); except on E: Exception do Fail('crop_outside', E); end;
  try MCrop(C, 2, 0, 1, 1); except on E: Exception do Fail('crop_inverted', E); end;
  D := Mzeros(3, 4);
  Show('stamp', MStamp(D, Meye(2), 1, 2));
  Show('stamp_source', D);
  Show('stampcol', MStampCol(Mzeros(3, 2), Mat(3, 1, [1, 2, 3]), 1));
  Show('stamprow', MStampRow(Mzeros(2, 3), Mat(1, 3, [1, 2, 3]), 1));
  try MStamp(D, Meye(2), 2, 0); except on E: Exception do Fail('stamp_bad', E); end;

  // sums and extremes
  Show('colsum', MColsum(A));
  Show('rowsum', MRowsum(A));
  C := Mat(2, 2, [3, -7, 5, 2]);
  Num('min', Mmin(C));
  Num('max', Mmax(C));
  Num('maxabs', MmaxAbs(C));
  Num('allnorm', MallNorm(C));

  // value semantics of assignment
  C := Meye(2);
  D := C;
  Msetv(D, 0, 0, 5);
  Show('copy_source', C);
  Show('copy_changed', D);
  D := C;
  MUsetv(D, 1, 1, 9);
  Show('ucopy_source', C);
  D := C;
  ArrayToMatrix(D, [1, 2, 3, 4]);
  Show('array_shared', C);

  // indices
  C := Meye(2);
  try Mgetv(C, 2, 0); except on E: Exception do Fail('get_outside', E); end;
  try Msetv(C, 0, 5, 1); except on E: Exception do Fail('set_outside', E); end;
  Num('uget_outside', MUgetv(C, 2, 0));
  MUsetv(C, 0, 5, 1);
  Show('uset_outside', C);
  Num('get', Mgetv(Mat(2, 2, [1, 2, 3, 4]), 1, 0));

  // new matrices and sizes
  Show('zeros', Mzeros(2, 3));
  Show('eye', Meye(3));
  Show('inc', Minc(2, 3));
  Show('random', Mrandom(3, 4));
  WriteLn('numrows=', MNumRows(A), ' numcols=', MNumCols(A));
  WriteLn('isgood=', MIsGood(Meye(2)), ' isgood_empty=', MIsGood(Mzeros(0, 0)));
  try MTestData(Meye(2), nr, nc); except on E: Exception do Fail('testdata', E); end;
  WriteLn('testdata_sizes=', nr, ',', nc);
  try MTestData(Mzeros(0, 0), nr, nc); except on E: Exception do Fail('testdata_empty', E); end;
  C := Minc(2, 2);
  MInit(C, 2, 2);
  Show('init_keeps', C);
  MSetSize(C, 1, 3);
  Show('setsize_shrinks', C);
  MSetSize(C, 2, 3);
  Show('setsize_grows', C);
  try ArrayToMatrix(C, [1, 2]); except on E: Exception do Fail('array_bad', E); end;
  try Madd(Mzeros(0, 0), Mzeros(0, 0)); except on E: Exception do Fail('add_empty', E); end;
  try Meye(0); except on E: Exception do Fail('eye0', E); end;

  // flips and row convolutions
  Show('hflip', MHflip(Mat(2, 2, [1, 2, 3, 4])));
  Show('hflip_row', MHflip(Minc(1, 3)));
  Show('hflip_wide', MHflip(Minc(2, 3)));
  try MHflip(Minc(3, 1)); except on E: Exception do Fail('hflip_tall', E); end;
  Show('conv', MConv(Mat(1, 3, [1, 2, 3]), Mat(1, 2, [1, 1])));
  Show('conv_rows', MConv(Mat(2, 2, [1, 2, 3, 4]), Mat(2, 2, [1, -1, 2, 0])));

  // files
  C := Mat(2, 2, [1.5, -2, 0.25, 1 / 3]);
  Msave(C, 'saved.txt');
  Show('loaded', Mload('saved.txt'));
  Show('load_plain', Mload('plain.txt'));
  Show('load_oneline', Mload('oneline.txt'));
  try Mload('short.txt'); except on E: Exception do Fail('load_short', E); end;

  // interpolation
  Surf := Mat(3, 3, [0, 1, 2, 10, 11, 12, 20, 21, 22]);
  Num('bilin', BiLinInterp(Surf, 0, 2, 0, 2, 0.5, 1.25));
  Num('bilin_scaled', BiLinInterp(Surf, 0, 1, 0, 1, 0.25, 0.25));
  Num('bilin_empty', BiLinInterp(Mzeros(0, 0), 0, 1, 0, 1, 0.5, 0.5));
  try BiLinInterp(Surf, 0, 2, 0, 2, 2, 1); except on E: Exception do Fail('bilin_edge', E); end;

  // the wire
  W := MatrixFromWire(ReadText('wire_in.txt'));
  Show('wire_back', W);
  W2 := MatrixFromWire(MatrixToWire(W));
  same := (W2.rows = W.rows) and (W2.cols = W.cols);
  for i := 0 to High(W.data) do
    same := same and (PQWord(@W.data[i])^ = PQWord(@W2.data[i])^);
  WriteLn('wire_roundtrip=', same);
  Show('wire_empty', MatrixFromWire('0;0'));
  try MatrixFromWire('2;2;1;2;3'); except on E: Exception do Fail('wire_count', E); end;
  try MatrixFromWire('1;1;abc'); except on E: Exception do Fail('wire_text', E); end;
end.
"""

# values Python sends: repr(float), the awkward ones included
_SPECIAL = [0.1, 1 / 3, -0.0, 0.0, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
            4.954856791370154e265, 123456789.125, -1e-5]  # fmt: skip


def _wire_values() -> list[float]:
    rng = random.Random(32)
    values = list(_SPECIAL)
    values += [rng.uniform(-10, 10) for _ in range(400)]
    values += [rng.random() * 10.0 ** rng.randint(-300, 300) for _ in range(400)]
    values += [struct.unpack("<d", struct.pack("<Q", rng.getrandbits(63)))[0] for _ in range(200)]
    return [v for v in values if math.isfinite(v)] + [math.inf, -math.inf, math.nan]


WIRE = _wire_values()


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> tuple[dict[str, str], Path]:
    """The check program's results by name, and its folder; compiled as the host is."""
    if shutil.which("fpc") is None:
        pytest.skip(f"Free Pascal (fpc) is not on the PATH: {INSTALL_HINT}")
    work = tmp_path_factory.mktemp("matrix")
    shutil.copy(UNIT, work / UNIT.name)
    (work / "t.pas").write_text(PROGRAM)
    (work / "plain.txt").write_text("1 2 3\n4 5 6\n")
    (work / "oneline.txt").write_text("1 2 3")
    (work / "short.txt").write_text("1 2\n3 4")
    (work / "wire_in.txt").write_text(f"1;{len(WIRE)};" + ";".join(repr(v) for v in WIRE) + "\n")
    build = subprocess.run(["fpc", "-O2", "-Cr", "-ve", "t.pas"], cwd=work, capture_output=True,
                           text=True)  # fmt: skip
    assert build.returncode == 0, build.stdout + build.stderr
    out = subprocess.run([str(work / "t")], cwd=work, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    results = dict(line.split("=", 1) for line in out.stdout.splitlines() if "=" in line)
    return results, work


@pytest.fixture(scope="module")
def res(run) -> dict[str, str]:
    return run[0]


def matrix(text: str) -> np.ndarray:
    """A wire text ``rows;cols;values...`` as an array."""
    assert not text.startswith("!"), text
    rows, cols, *values = text.split(";")
    return np.array([float(v) for v in values], dtype=float).reshape(int(rows), int(cols))


def error(text: str) -> str:
    assert text.startswith("!"), f"expected an exception, got {text}"
    return text[1:]


A = np.array([[1, 2], [3, 4], [5, 6]], dtype=float)
B = np.array([[7, 8, 9], [10, 11, 12]], dtype=float)
T = np.array([[2, -1, 0], [-1, 2, -1], [0, -1, 2]], dtype=float)
P = np.array([[0, 1, 2], [1, 0, 3], [4, -3, 8]], dtype=float)


def test_product_and_its_size_check(res) -> None:
    assert np.array_equal(matrix(res["mult"]), A @ B)
    assert error(res["mult_bad"]) == "Exception: Cannot multiply matrix (3,2) with matrix (3,2)"
    # a result assigned over one of its arguments
    assert np.array_equal(matrix(res["mult_self"]), np.array([[2, 3], [6, 11]]))


def test_transpose(res) -> None:
    assert np.array_equal(matrix(res["tran"]), A.T)
    assert np.array_equal(matrix(res["tran_self"]), np.arange(6.0).reshape(2, 3).T)


def test_element_wise_arithmetic(res) -> None:
    assert np.array_equal(matrix(res["add"]), 2 * A)
    assert np.array_equal(matrix(res["sub"]), 2 * A)
    assert np.array_equal(matrix(res["neg"]), -A)
    assert np.array_equal(matrix(res["addreal"]), A + 0.5)
    assert np.array_equal(matrix(res["subreal"]), A - 0.5)
    assert np.array_equal(matrix(res["multreal"]), -2 * A)
    assert np.array_equal(matrix(res["elem"]), A * A)
    assert error(res["add_bad"]) == "Exception: Cannot add matrix (3,2) with matrix (2,3)"
    assert error(res["sub_bad"]) == "Exception: Cannot subtract matrix (3,2) with matrix (2,3)"
    # SimTwo's spelling
    assert error(res["elem_bad"]) == (
        "Exception: Cannot Element-wise mutiply matrix (3,2) with matrix (2,3)"
    )


def test_inverse_of_a_known_matrix(res) -> None:
    # the inverse of the 3×3 second-difference matrix is [[3,2,1],[2,4,2],[1,2,3]] / 4
    known = np.array([[3, 2, 1], [2, 4, 2], [1, 2, 3]]) / 4
    assert np.allclose(matrix(res["inv"]), known, rtol=0, atol=1e-14)
    assert np.allclose(matrix(res["inv_fast"]), known, rtol=0, atol=1e-14)
    assert np.allclose(matrix(res["inv_check"]), np.eye(3), rtol=0, atol=1e-14)
    # a zero diagonal: both need pivoting
    assert np.allclose(matrix(res["inv_p"]), np.linalg.inv(P), rtol=0, atol=1e-13)
    assert np.allclose(matrix(res["inv_fast_p"]), np.linalg.inv(P), rtol=0, atol=1e-13)


def test_a_singular_inverse_raises_simtwos_message(res) -> None:
    # [[1,2],[2,4]]: the second pivot is exactly 0 in both eliminations; Minv's limit is
    # 1e-15 of the largest element (4), Minv_fast's 1e-10
    message, limit = error(res["inv_singular"]).split(" max element = ")
    assert message == "Exception: Singular matrix: Pivot is 0,"
    assert float(limit) == 4 * 1e-15
    assert error(res["inv_fast_singular"]) == "Exception: Singular matrix: Pivot is 0"
    assert error(res["inv_nonsquare"]) == "Exception: Cannot invert non-square matrix"


def test_power(res) -> None:
    assert np.array_equal(matrix(res["pow10"]), [[89, 55], [55, 34]])  # Fibonacci numbers
    assert np.array_equal(matrix(res["pow7"]), [[21, 13], [13, 8]])
    assert np.array_equal(matrix(res["pow1"]), T)
    inv = np.linalg.inv(T)
    assert np.allclose(matrix(res["pow_neg2"]), inv @ inv, rtol=0, atol=1e-14)
    # SimTwo's MPower(M, 0) returns Meye(0), whose loop runs past an empty matrix
    assert error(res["pow0"]).startswith("EAccessViolation: Access violation: SimTwo's Meye")
    assert error(res["pow_nonsquare"]) == (
        "Exception: Cannot multiply matrix (3,2) with matrix (3,2)"
    )


def test_crop_and_stamp(res) -> None:
    inc = np.arange(20.0).reshape(4, 5)
    assert np.array_equal(matrix(res["crop"]), inc[1:3, 2:5])
    assert np.array_equal(matrix(res["onecol"]), inc[:, 3:4])
    assert np.array_equal(matrix(res["onerow"]), inc[2:3, :])
    assert error(res["crop_outside"]) == "Exception: Invalid number of rows/cols:4/1"
    assert error(res["crop_inverted"]) == "Exception: Invalid number of rows/cols:0/2"
    stamped = np.zeros((3, 4))
    stamped[1:3, 2:4] = np.eye(2)
    assert np.array_equal(matrix(res["stamp"]), stamped)
    assert np.array_equal(matrix(res["stamp_source"]), np.zeros((3, 4)))  # M is unchanged
    assert np.array_equal(matrix(res["stampcol"]), [[0, 1], [0, 2], [0, 3]])
    assert np.array_equal(matrix(res["stamprow"]), [[0, 0, 0], [1, 2, 3]])
    # SimTwo's message names M's size first
    assert error(res["stamp_bad"]) == "Exception: Matrix(3,4) does not fit im matrix(2,2)!"


def test_sums_and_extremes(res) -> None:
    assert np.array_equal(matrix(res["colsum"]), [[9, 12]])
    assert np.array_equal(matrix(res["rowsum"]), [[3], [7], [11]])
    assert float(res["min"]) == -7
    assert float(res["max"]) == 5
    assert float(res["maxabs"]) == 7
    assert math.isclose(float(res["allnorm"]), math.sqrt(9 + 49 + 25 + 4), rel_tol=1e-15)


def test_assignment_copies_on_write_as_simtwo(res) -> None:
    # B := A; Msetv(B, ...) leaves A alone: Msetv and MUsetv make the data their own first
    assert np.array_equal(matrix(res["copy_source"]), np.eye(2))
    assert np.array_equal(matrix(res["copy_changed"]), [[5, 0], [0, 1]])
    assert np.array_equal(matrix(res["ucopy_source"]), np.eye(2))
    # SimTwo's ArrayToMatrix writes into the shared data without making it its own
    assert np.array_equal(matrix(res["array_shared"]), [[1, 2], [3, 4]])


def test_indices_are_zero_based_and_checked(res) -> None:
    assert float(res["get"]) == 3
    assert error(res["get_outside"]) == (
        "Exception: Invalid (row,col) value. Matrix is (2,2), element required is (2,0)"
    )
    assert error(res["set_outside"]) == (
        "Exception: Invalid (row,col) value. Matrix is (2,2), element required is (0,5)"
    )
    assert float(res["uget_outside"]) == 0
    assert np.array_equal(matrix(res["uset_outside"]), np.eye(2))


def test_new_matrices_and_sizes(res) -> None:
    assert np.array_equal(matrix(res["zeros"]), np.zeros((2, 3)))
    assert np.array_equal(matrix(res["eye"]), np.eye(3))
    assert np.array_equal(matrix(res["inc"]), [[0, 1, 2], [3, 4, 5]])
    rnd = matrix(res["random"])
    assert rnd.shape == (3, 4) and ((rnd >= 0) & (rnd < 1)).all()
    assert res["numrows"] == "3 numcols=2"
    # SimTwo compares the element count with a byte count: no matrix passes
    assert res["isgood"] == "FALSE isgood_empty=FALSE"
    assert error(res["testdata"]) == "Exception: Invalid matrix: incompatible data size"
    assert res["testdata_sizes"] == "2,2"
    assert error(res["testdata_empty"]) == "Exception: Invalid matrix: nil data"
    # MInit/MSetSize keep the leading values in row-major order, new ones are 0
    assert np.array_equal(matrix(res["init_keeps"]), [[0, 1], [2, 3]])
    assert np.array_equal(matrix(res["setsize_shrinks"]), [[0, 1, 2]])
    assert np.array_equal(matrix(res["setsize_grows"]), [[0, 1, 2], [0, 0, 0]])
    assert error(res["array_bad"]) == "Exception: Const Array size does not match Matrix size"
    assert error(res["add_empty"]).startswith("EAccessViolation: Access violation: SimTwo's Madd")
    assert error(res["eye0"]).startswith("EAccessViolation: Access violation: SimTwo's Meye")


def test_hflip_and_row_convolution(res) -> None:
    assert np.array_equal(matrix(res["hflip"]), [[2, 1], [4, 3]])
    assert np.array_equal(matrix(res["hflip_row"]), [[2, 1, 0]])
    # SimTwo steps through the result with the row count as row length: [[0,1,2],[3,4,5]]
    # goes to result[c + 2r] = M[r, 2 - c]
    assert np.array_equal(matrix(res["hflip_wide"]), [[2, 1, 5], [4, 3, 0]])
    assert error(res["hflip_tall"]).startswith("EAccessViolation")
    assert np.array_equal(matrix(res["conv"]), [np.convolve([1, 2, 3], [1, 1])])
    rows = [np.convolve(a, b) for a in ([1, 2], [3, 4]) for b in ([1, -1], [2, 0])]
    assert np.array_equal(matrix(res["conv_rows"]), rows)


def test_save_and_load_in_simtwos_text_format(run) -> None:
    res, work = run
    saved = (work / "saved.txt").read_bytes()
    lines = saved.split(b"\r\n")
    assert lines[-1] == b"" and len(lines) == 3  # one CR LF ended line per row
    # each value as Pascal writes a Double, then a space
    assert lines[0] == b" 1.5000000000000000E+000 -2.0000000000000000E+000 "
    assert [float(v) for v in lines[1].split()] == pytest.approx([0.25, 1 / 3], rel=1e-15)
    expected = [[1.5, -2], [0.25, 1 / 3]]
    assert np.allclose(matrix(res["loaded"]), expected, rtol=1e-15, atol=0)
    assert np.array_equal(matrix(res["load_plain"]), [[1, 2, 3], [4, 5, 6]])
    # SimTwo counts one value less than a file holds when its last number ends the file
    assert np.array_equal(matrix(res["load_oneline"]), [[1, 2]])
    assert error(res["load_short"]) == "Exception: Bad file format: cannot load matrix"


def test_bilinear_interpolation(res) -> None:
    # surface(r, c) = 10 r + c, rows along y, columns along x. With xmin = ymin = 0 and a node
    # spacing of 1: plain bilinear, (x, y) = (0.5, 1.25) between 10, 11 (row 1) and 20, 21
    assert float(res["bilin"]) == 10.5 + 0.25 * 10
    # SimTwo's formula puts node ix at ix * dx: with dx = dy = 2 (range 0..1 over 3 nodes) the
    # point (0.25, 0.25) interpolates 0, 1 and 10, 11 at 0.25 / 2 of the way: 0.125 + 1.25
    assert float(res["bilin_scaled"]) == 1.375
    assert float(res["bilin_empty"]) == 0
    assert error(res["bilin_edge"]) == (
        "Exception: Invalid (row,col) value. Matrix is (3,3), element required is (1,3)"
    )


def test_wire_round_trip(res) -> None:
    back = res["wire_back"].split(";")
    assert back[:2] == ["1", str(len(WIRE))]
    for sent, text in zip(WIRE, back[2:], strict=True):
        got = float(text)
        if math.isnan(sent):
            assert math.isnan(got)
        elif math.isinf(sent) or sent == 0:
            assert struct.pack("<d", got) == struct.pack("<d", sent), (sent, text)  # -0 too
        else:  # Free Pascal's StrToFloat may land one unit in the last place off
            assert abs(got - sent) <= math.ulp(sent), (sent, text)
    assert res["wire_roundtrip"] == "TRUE"
    assert res["wire_empty"] == "0;0"
    assert error(res["wire_count"]).startswith("Exception: MatrixFromWire: 3 values for")
    assert error(res["wire_text"]).startswith('Exception: MatrixFromWire: "abc" is not a number')
