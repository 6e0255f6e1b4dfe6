"""The host's pure-Pascal units (pascal/host/simtwoutils, simtwonet, simtwogui) against values
worked out by hand from SimTwo's definitions (Utils.pas, rlan.pas, PascalScript's run time).

One program exercises them all; it is compiled once with the host's flags and its output read
as ``key value`` lines."""

from __future__ import annotations

import math
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from pascal.build import INSTALL_HINT

HOST = Path(__file__).resolve().parents[1] / "pascal" / "host"
UNITS = ("simtwoutils.pas", "simtwonet.pas", "simtwogui.pas")

PROGRAM = r"""
program t;
{$mode delphi}{$H+}
uses SysUtils, Classes, Math, Variants, simtwoutils, simtwonet, simtwogui;

procedure Put(const key, value: string);
begin
  System.WriteLn(key, ' ', value);
end;

procedure Num(const key: string; v: Double);
begin
  Put(key, FloatToStrF(v, ffExponent, 17, 3));
end;

function Hex(const s: string): string;
var
  i: LongInt;
begin
  Result := '';
  for i := 1 to Length(s) do
    Result := Result + IntToHex(Ord(s[i]), 2);
end;

var
  rx, ry, zero: Double;
  zi, n: LongInt;
  s, caught: string;
  buf: TUDPBuffer;
  c: TCanvas;
  ext: TExtents;
  colors: array of TPoint3D;
  tri: TTriangles;
  stat: array[0..4] of Double;
  dyn: array of LongInt;
  v: Variant;
  r: Double;
begin
  Num('norm_pi', NormalizeAngle(Pi));
  Num('norm_minus_pi', NormalizeAngle(-Pi));
  Num('norm_7', NormalizeAngle(7));
  Num('norm_minus_3pi_2', NormalizeAngle(-3 * Pi / 2));
  Num('diff_pi_0', DiffAngle(Pi, 0));
  Num('diff_0_pi', DiffAngle(0, Pi));
  Num('diff_3_m3', DiffAngle(3, -3));
  Num('diff_wrap', DiffAngle(0.1, 2 * Pi - 0.1));
  Num('sign_0', Sign(0));
  Num('sign_neg', Sign(-2.5));
  Num('sat_hi', Sat(5, 2));
  Num('sat_lo', Sat(-5, 2));
  Num('sat_in', Sat(1.5, 2));
  Num('dist', Dist(3, 4));
  Num('atan2_00', ATan2(0, 0));
  Num('atan2_tiny', ATan2(1e-11, 1e-11));
  Num('atan2_11', ATan2(1, 1));
  Num('atan2_0m1', ATan2(0, -1));
  Num('atan2_m1m1', ATan2(-1, -1));
  Num('acos2', ACos2(-1, 0.5));
  Num('acos2_clamped', ACos2(1, 2));
  Num('asin2', ASin2(0.5, 1));
  Num('asin2_q2', ASin2(0.5, -1));
  Num('asin2_q3', ASin2(-0.5, -1));
  Num('deg', Deg(Pi));
  Num('rad', Rad(180));
  r := TranslateAndRotate(rx, ry, 1, 0, 1, 2, Pi / 2);
  Num('tr_x', rx); Num('tr_y', ry); Num('tr_result', r);
  RotateAndTranslate(rx, ry, 1, 0, 1, 2, Pi / 2);
  Num('rt_x', rx); Num('rt_y', ry);
  RotateAroundPoint(rx, ry, 2, 1, 1, 1, Pi / 2);
  Num('rp_x', rx); Num('rp_y', ry);
  Put('float_as_integer_1', IntToStr(FloatAsInteger(1.0)));
  Put('float_as_integer_m2', IntToStr(FloatAsInteger(-2.0)));
  Num('integer_as_float', IntegerAsFloat($40490FDB));
  Put('rgb', IntToStr(RGBToColor(1, 2, 3)));
  Put('rgb_red_is_clRed', BoolToStr(RGBToColor(255, 0, 0) = clRed, True));

  Put('padl', '[' + PadL('ab', 5) + ']');
  Put('padr', '[' + PadR('ab', 5) + ']');
  Put('padz', '[' + PadZ('42', 5) + ']');
  Put('padz_long', '[' + PadZ('123456', 3) + ']');
  Put('replicate', Replicate('x', 3));
  Put('strget', StrGet('hello', 2));
  s := 'hello';
  StrSet('J', 1, s);
  Put('strset', s);
  Put('int64', Int64ToStr(Int64(1) shl 40));
  try
    StrGet('hello', 6);
  except
    Put('strget_out', IntToStr(Ord(ExceptionType)) + '|' + ExceptionParam);
  end;

  Put('outside_type', IntToStr(Ord(ExceptionType)));
  try
    RaiseException(erCustomError, 'boom');
  except
    on E: Exception do
      Put('custom', IntToStr(Ord(ExceptionType)) + '|' + ExceptionParam + '|' + E.Message);
  end;
  try
    RaiseException(erException, 'x');
  except
    on E: Exception do Put('exception_message', E.Message);
  end;
  try
    try
      RaiseException(erCustomError, 'again');
    except
      RaiseLastException;
    end;
  except
    Put('reraised', ExceptionParam);
  end;
  zi := 0;
  try
    n := 1 div zi;
  except
    Put('div_zero', IntToStr(Ord(ExceptionType)));
  end;
  zi := 5;
  try
    stat[zi] := 1;
  except
    Put('range', IntToStr(Ord(ExceptionType)) + '|' + ExceptionParam);
  end;
  try
    n := StrToInt('nope');
  except
    Put('convert', IntToStr(Ord(ExceptionType)));
  end;
  Put('to_string_div', ExceptionToString(ErDivideByZero, ''));
  Put('to_string_call', ExceptionToString(erCouldNotCallProc, 'P'));
  RaiseException(ErNoError, 'ignored');
  RaiseLastException;

  Put('len_static', IntToStr(GetArrayLength(stat)));
  SetArrayLength(dyn, 7);
  Put('len_dyn', IntToStr(GetArrayLength(dyn)) + '|' + IntToStr(Length(dyn)));
  v := VarArrayCreate([0, 2], varVariant);
  VarArraySet(42, 1, v);
  Put('vararray', IntToStr(Integer(VarArrayGet(v, 1))));
  Put('unassigned', BoolToStr(VarIsEmpty(Unassigned) and VarIsNull(Null), True));
  Put('shortcut_ctrl_s', ShortCutToText($4000 or Ord('S')));
  Put('shortcut_shift_f1', ShortCutToText($2000 or $70));
  Put('text_ctrl_s', IntToStr(TextToShortCut('Ctrl+S')));
  Put('text_shift_ctrl_del', IntToStr(TextToShortCut('shift+ctrl+del')));
  Put('text_bad', IntToStr(TextToShortCut('nonsense')));

  ClearUDPBuffer(buf);
  buf.ReadDisp := 0;
  NetPutByte(buf, $AB);
  NetPutWord(buf, $1234);
  NetPutShort(buf, -2);
  NetPutInt(buf, -100000);
  NetPutFloat(buf, 1.5);
  NetPutString(buf, 'Hi');
  NetPutAngle(buf, Pi / 2);
  NetPutAngle(buf, Pi);
  NetPutAngle(buf, -Pi / 2);
  Put('packet', Hex(NetStringBuffer(buf)));
  Put('mess_size', IntToStr(buf.MessSize));
  NetBufferSeek(buf, 0);
  Put('peek', IntToStr(NetPeekByte(buf)) + '|' + IntToStr(buf.ReadDisp));
  Put('get_byte', IntToStr(NetGetByte(buf)));
  Put('get_word', IntToStr(NetGetWord(buf)));
  Put('get_short', IntToStr(NetGetShort(buf)));
  Put('get_int', IntToStr(NetGetInt(buf)));
  Num('get_float', NetGetFloat(buf));
  Put('get_string', NetGetString(buf));
  Num('get_angle_half_pi', NetGetAngle(buf));
  Num('get_angle_pi', NetGetAngle(buf));
  Num('get_angle_minus_half_pi', NetGetAngle(buf));
  Put('peek_at_end', IntToStr(NetPeekByte(buf)));
  try
    NetGetByte(buf);
  except
    on E: Exception do Put('read_past', E.Message);
  end;
  NetBufferSeek(buf, -1);
  Put('seek_minus_1', IntToStr(buf.ReadDisp));
  NetBufferSeek(buf, 999);
  Put('seek_past', IntToStr(buf.ReadDisp));
  ClearUDPBuffer(buf);
  Put('cleared', IntToStr(buf.MessSize) + '|' + IntToStr(buf.ReadDisp) + '|'
    + IntToStr(NetPeekByte(buf)));
  for n := 1 to 1498 do
    NetPutByte(buf, n mod 256);
  try
    NetPutWord(buf, 1);
  except
    on E: Exception do Put('word_at_1498', E.Message + '|' + IntToStr(buf.MessSize));
  end;
  NetPutByte(buf, 7);
  try
    NetPutByte(buf, 8);
  except
    on E: Exception do Put('byte_at_1499', E.Message + '|' + IntToStr(buf.MessSize));
  end;
  Put('full_length', IntToStr(Length(NetStringBuffer(buf))));

  c := GetSolidCanvas(0, 0);
  c.Pen.Color := clRed;
  c.Pen.Width := 3;
  c.Pen.Style := psDash;
  c.Brush.Color := clBlue;
  c.Brush.Style := bsClear;
  c.Font.Size := 12;
  c.Font.Style := [fsBold];
  c.Font.Color := clWhite;
  c.MoveTo(0, 0);
  c.LineTo(10, 10);
  c.Rectangle(0, 0, 5, 5);
  c.Ellipse(1, 1, 4, 4);
  c.FillRect(Rect(0, 0, 5, 5));
  c.TextOut(1, 1, 'hello');
  c.Pixels[2, 2] := clRed;
  Put('canvas', IntToStr(c.Pen.Color) + '|' + IntToStr(c.Pen.Width) + '|'
    + IntToStr(c.Pixels[2, 2]) + '|' + IntToStr(c.TextWidth('hello')));
  Put('canvas_shared', BoolToStr(GetObstacleCanvas(3) = c, True));
  SolidCanvasClear(0, 0);

  ext := GetPaintTargetExtents(0);
  SetLength(colors, 2);
  SetResultTrianglesColor(0, colors);
  tri := GetPaintTargetTriangles(0);
  SetPaintTargetPaintMode(0, pmHeatmap);
  SetSprayGunOn(0);
  SetSprayGunOff(0);
  ResetPaintTargetPaint(0);
  Put('spray', FloatToStr(ext.Max.x + ext.Min.z + CalculateSprayCoverage(0)
    + CalculateAvgSprayThickness(0) + GetPaintGunMinDist(0)) + '|' + IntToStr(Length(tri))
    + '|' + IntToStr(Length(CalculateSprayThicknessHistogram(0, 10))));
  SetFireScale(1, 1, 1);
  SetFirePosition(0, 0, 0);
  StartFire;
  StopFire;
  StartSolidFire(0, 0);
  StopSolidFire(0, 0);

  Put('vk', IntToStr(VK_UP) + '|' + IntToStr(VK_F24) + '|' + IntToStr(VK_NUMPAD0) + '|'
    + IntToStr(VK_PRIOR) + '|' + IntToStr(VK_SPACE));
  Put('colours', IntToStr(clRed) + '|' + IntToStr(clBlue) + '|' + IntToStr(clNone) + '|'
    + IntToStr(clScrollBar));
  zero := 0;
  Put('done', FloatToStr(zero));
end.
"""


@pytest.fixture(scope="module")
def out(tmp_path_factory) -> dict[str, str]:
    """The test program's ``key value`` lines; skips where Free Pascal is not installed."""
    fpc = shutil.which("fpc")
    if fpc is None:
        pytest.skip(f"Free Pascal (fpc) is not on the PATH: {INSTALL_HINT}")
    work = tmp_path_factory.mktemp("pascal-units")
    for unit in UNITS:
        shutil.copy(HOST / unit, work / unit)
    (work / "t.pas").write_text(PROGRAM)
    # the host's flags (pascal/build.py): range checks on, errors only
    build = subprocess.run([fpc, "-O2", "-Cr", "-ve", f"-FE{work}", "t.pas"], cwd=work,
                           capture_output=True, text=True)  # fmt: skip
    assert build.returncode == 0, build.stdout + build.stderr
    run = subprocess.run([str(work / "t")], capture_output=True, text=True, timeout=30)
    assert run.returncode == 0, run.stdout + run.stderr
    lines = dict(line.split(" ", 1) for line in run.stdout.splitlines())
    assert lines["done"] == "0"
    return lines


def num(out: dict[str, str], key: str) -> float:
    return float(out[key])


# --- Utils.pas ---------------------------------------------------------------------------------


def test_angles_wrap_into_simtwos_half_open_range(out) -> None:
    # NormalizeAngle: Frac((a + pi) / 2pi) * 2pi - pi, so +pi and -pi both give -pi
    assert num(out, "norm_pi") == pytest.approx(-math.pi, abs=1e-12)
    assert num(out, "norm_minus_pi") == pytest.approx(-math.pi, abs=1e-12)
    assert num(out, "norm_7") == pytest.approx(7 - 2 * math.pi, abs=1e-12)
    assert num(out, "norm_minus_3pi_2") == pytest.approx(math.pi / 2, abs=1e-12)


def test_angle_differences_keep_both_ends(out) -> None:
    assert num(out, "diff_pi_0") == pytest.approx(math.pi, abs=1e-12)
    assert num(out, "diff_0_pi") == pytest.approx(-math.pi, abs=1e-12)
    assert num(out, "diff_3_m3") == pytest.approx(6 - 2 * math.pi, abs=1e-12)
    assert num(out, "diff_wrap") == pytest.approx(0.2, abs=1e-12)


def test_sign_of_zero_is_one_and_sat_clamps(out) -> None:
    assert num(out, "sign_0") == 1  # Math's Sign(0) would be 0: SimTwo's shadows it
    assert num(out, "sign_neg") == -1
    assert (num(out, "sat_hi"), num(out, "sat_lo"), num(out, "sat_in")) == (2, -2, 1.5)
    assert num(out, "dist") == pytest.approx(5, abs=1e-12)


def test_atan2_and_the_clamped_inverses(out) -> None:
    assert num(out, "atan2_00") == 0
    assert num(out, "atan2_tiny") == 0  # both below 1e-10
    assert num(out, "atan2_11") == pytest.approx(math.pi / 4, abs=1e-12)
    assert num(out, "atan2_0m1") == pytest.approx(math.pi, abs=1e-12)
    assert num(out, "atan2_m1m1") == pytest.approx(-3 * math.pi / 4, abs=1e-12)
    assert num(out, "acos2") == pytest.approx(-math.pi / 3, abs=1e-12)
    assert num(out, "acos2_clamped") == pytest.approx(0, abs=1e-12)
    assert num(out, "asin2") == pytest.approx(math.pi / 6, abs=1e-12)
    # SimTwo's second and third quadrants: pi + arcsin(y) and -pi + arcsin(y)
    assert num(out, "asin2_q2") == pytest.approx(math.pi + math.pi / 6, abs=1e-12)
    assert num(out, "asin2_q3") == pytest.approx(-math.pi - math.pi / 6, abs=1e-12)
    assert num(out, "deg") == pytest.approx(180, abs=1e-12)
    assert num(out, "rad") == pytest.approx(math.pi, abs=1e-12)


def test_the_rotate_and_translate_helpers(out) -> None:
    # (1, 0) + (1, 2) = (2, 2), turned a quarter: (-2, 2)
    assert (num(out, "tr_x"), num(out, "tr_y")) == pytest.approx((-2, 2), abs=1e-12)
    assert num(out, "tr_result") == 0
    # (1, 0) turned a quarter: (0, 1), + (1, 2): (1, 3)
    assert (num(out, "rt_x"), num(out, "rt_y")) == pytest.approx((1, 3), abs=1e-12)
    # (2, 1) about (1, 1): (1, 0) turned to (0, 1), back: (1, 2)
    assert (num(out, "rp_x"), num(out, "rp_y")) == pytest.approx((1, 2), abs=1e-12)


def test_float_bits_and_colours(out) -> None:
    assert int(out["float_as_integer_1"]) == 0x3F800000
    assert int(out["float_as_integer_m2"]) == 0xC0000000 - 2**32
    assert num(out, "integer_as_float") == pytest.approx(3.14159274, abs=1e-7)
    assert int(out["rgb"]) == 0x030201
    assert out["rgb_red_is_clRed"] == "True"


# --- PascalScript's built-ins -------------------------------------------------------------------


def test_pascalscript_string_helpers(out) -> None:
    assert out["padl"] == "[   ab]"
    assert out["padr"] == "[ab   ]"
    assert out["padz"] == "[00042]"
    assert out["padz_long"] == "[123456]"  # never shortened
    assert out["replicate"] == "xxx"
    assert out["strget"] == "e"
    assert out["strset"] == "Jello"
    assert out["int64"] == str(1 << 40)
    assert out["strget_out"] == "24|Out of string range"  # erCustomError


def test_pascalscript_exceptions(out) -> None:
    assert out["outside_type"] == "0"  # ErNoError outside an except block
    assert out["custom"] == "24|boom|boom"
    assert out["exception_message"] == "Exception: x"
    assert out["reraised"] == "again"
    assert out["div_zero"] == "15"  # ErDivideByZero
    assert out["range"] == "10|"  # ErOutOfRange, no parameter
    assert out["convert"] == "20"  # erException
    assert out["to_string_div"] == "divide by Zero"
    assert out["to_string_call"] == "Could not call proc (P)"


def test_pascalscript_arrays_variants_and_shortcuts(out) -> None:
    assert out["len_static"] == "5"
    assert out["len_dyn"] == "7|7"
    assert out["vararray"] == "42"
    assert out["unassigned"] == "True"
    assert out["shortcut_ctrl_s"] == "Ctrl+S"
    assert out["shortcut_shift_f1"] == "Shift+F1"
    assert int(out["text_ctrl_s"]) == 0x4000 + ord("S")
    assert int(out["text_shift_ctrl_del"]) == 0x2000 + 0x4000 + 0x2E
    assert out["text_bad"] == "0"


# --- rlan.pas -----------------------------------------------------------------------------------


def test_a_udp_buffer_packet_is_simtwos_little_endian_bytes(out) -> None:
    packet = bytes.fromhex(out["packet"])
    assert packet == bytes.fromhex(
        "AB"  # byte
        "3412"  # word $1234
        "FEFF"  # short -2
        "6079FEFF"  # int -100000
        "0000C03F"  # float 1.5
        "0200"  # string: uint16 length 2,
        "4869"  # then "Hi"
        "14B8"  # angle pi/2: round((pi/2 + pi) * 10000) = 47124
        "0000"  # angle pi: normalized to -pi, so 0
        "5C3D"  # angle -pi/2: 15708
    )
    assert int(out["mess_size"]) == len(packet) == 23


def test_a_udp_buffer_reads_back_what_was_written(out) -> None:
    assert out["peek"] == "171|0"  # the byte, ReadDisp unmoved
    assert out["get_byte"] == "171"
    assert out["get_word"] == str(0x1234)
    assert out["get_short"] == "-2"
    assert out["get_int"] == "-100000"
    assert num(out, "get_float") == 1.5
    assert out["get_string"] == "Hi"
    assert num(out, "get_angle_half_pi") == pytest.approx(4.7124 - math.pi, abs=1e-12)
    assert num(out, "get_angle_pi") == pytest.approx(-math.pi, abs=1e-12)
    assert num(out, "get_angle_minus_half_pi") == pytest.approx(1.5708 - math.pi, abs=1e-12)
    assert out["peek_at_end"] == "0"
    assert out["read_past"] == "Read: UDP Message size too big"
    assert out["seek_minus_1"] == out["seek_past"] == "23"  # -1 and past the end: MessSize


def test_a_udp_buffer_holds_1499_bytes_and_clearing_keeps_readdisp(out) -> None:
    assert out["cleared"] == "0|23|0"  # MessSize 0, ReadDisp still 23, peek past: 0
    assert out["word_at_1498"] == "Write: UDP Message size too big|1498"
    assert out["byte_at_1499"] == "Write: UDP Message size too big|1499"
    assert out["full_length"] == "1499"


# --- the GUI, headless ---------------------------------------------------------------------------


def test_a_canvas_keeps_settings_and_draws_nothing(out) -> None:
    assert out["canvas"] == "255|3|0|0"  # pen colour and width kept; no pixel, no text width
    assert out["canvas_shared"] == "True"
    assert out["spray"] == "0|0|0"


def test_key_codes_and_colours_have_windows_and_lcl_values(out) -> None:
    assert out["vk"] == "38|135|96|33|32"
    assert out["colours"] == f"{0x0000FF}|{0xFF0000}|{0x1FFFFFFF}|{-(2**31)}"
    source = (HOST / "simtwogui.pas").read_text(encoding="latin-1")
    codes = dict(re.findall(r"^\s*(VK_\w+) = \$([0-9A-F]{2});$", source, re.MULTILINE))
    assert len(codes) == 101  # SimTwo's list (ODERobotsPublished.pas)
    assert int(codes["VK_UP"], 16) == 38 and int(codes["VK_OEM_CLEAR"], 16) == 254
    assert "VK_A" not in codes  # SimTwo registers no letters: scripts write Ord('A')
