{ SimTwo's pure-Pascal script functions for the headless host: the maths of SimTwo's Utils.pas
  (and the Utils-style helpers SimTwo registers beside them), and PascalScript's built-ins that
  Free Pascal lacks, with PascalScript's meanings.

  Only names a SimTwo script sees are in this interface (pascal/funclist.py and `pascal check`
  read it). Angles are radians unless a name says degrees. What Free Pascal already gives with
  PascalScript's meaning is not redeclared: Unassigned, Null, VarIsEmpty, VarIsNull, VarType
  (unit Variants), StringOfChar, IntToStr, StrToInt64(Def), AnsiUpperCase, Copy, Pos, ...

  Two things differ from SimTwo by necessity: GetArrayLength/SetArrayLength are overloads for
  the common element types (PascalScript takes any array), and ExceptionProc/ExceptionPos are 0
  (there is no script byte code to point into). }
unit simtwoutils;

{$mode delphi}{$H+}

interface

uses
  SysUtils, Types, Variants;

type
  { SimTwo's 3-D point (ODERobotsPublished.pas), metres in the frame the function names. It is
    here, in the unit every other host unit may use, so that one type serves them all. }
  TPoint3D = record
    x, y, z: Double;
  end;

  { PascalScript's run-time error codes (uPSRuntime's TPSError, in its order): what
    ExceptionType answers and RaiseException takes. }
  TIFException = (ErNoError, erCannotImport, erInvalidType, ErInternalError, erInvalidHeader,
    erInvalidOpcode, erInvalidOpcodeParameter, erNoMainProc, erOutOfGlobalVarsRange,
    erOutOfProcRange, ErOutOfRange, erOutOfStackRange, ErTypeMismatch, erUnexpectedEof,
    erVersionError, ErDivideByZero, ErMathError, erCouldNotCallProc, erOutofRecordRange,
    erOutOfMemory, erException, erNullPointerException, erNullVariantError,
    erInterfaceNotSupported, erCustomError);

  { PascalScript's array of Variant. }
  TVariantArray = array of Variant;

{ --- SimTwo's Utils.pas ---------------------------------------------------------------------- }

{ ang wrapped to [-pi, pi): Utils' Frac-based modulo, so NormalizeAngle(pi) = -pi. }
function NormalizeAngle(ang: Double): Double;
{ a1 - a2 wrapped to [-pi, pi] (both ends: DiffAngle(pi, 0) = pi, DiffAngle(0, pi) = -pi). }
function DiffAngle(a1: Double; a2: Double): Double;
{ sqrt(x^2 + y^2). }
function Dist(x: Double; y: Double): Double;
{ The angle of (x, y) in (-pi, pi]; 0 when |x| and |y| are both below 1e-10. }
function ATan2(y: Double; x: Double): Double;
{ arccos of x clamped to [-1, 1], negated when y < 0. }
function ACos2(y: Double; x: Double): Double;
{ arcsin of y clamped to [-1, 1] for x >= 0; for x < 0, pi + arcsin(y) when y > 0, else
  -pi + arcsin(y) (SimTwo's formula, kept as it is). }
function ASin2(y: Double; x: Double): Double;
{ -1 for a < 0, else 1: Sign(0) = 1. }
function Sign(a: Double): Double;
{ a clamped to [-limit, limit]. }
function Sat(a: Double; limit: Double): Double;
{ Radians to degrees and back. }
function Deg(angle: Double): Double;
function Rad(angle: Double): Double;
{ (rx, ry) := the point (px + tx, py + ty) rotated by teta about the origin. SimTwo registers
  these procedures as functions, so the result it returns is undefined; here it is 0. }
function TranslateAndRotate(var rx: Double; var ry: Double; px: Double; py: Double; tx: Double;
  ty: Double; teta: Double): Double;
{ (rx, ry) := (px, py) rotated by teta about the origin, then moved by (tx, ty); returns 0. }
function RotateAndTranslate(var rx: Double; var ry: Double; px: Double; py: Double; tx: Double;
  ty: Double; teta: Double): Double;
{ (rx, ry) := (px, py) rotated by teta about (cx, cy); returns 0. }
function RotateAroundPoint(var rx: Double; var ry: Double; px: Double; py: Double; cx: Double;
  cy: Double; teta: Double): Double;
{ The IEEE-754 bits of a Single as a LongInt, and back (FloatAsInteger(1.0) = $3F800000). }
function FloatAsInteger(X: Single): LongInt;
function IntegerAsFloat(X: LongInt): Single;
{ A colour as LCL builds it: R + G shl 8 + B shl 16 ($BBGGRR). }
function RGBToColor(R: Byte; G: Byte; B: Byte): LongInt;

{ --- PascalScript's strings -------------------------------------------------------------------- }

{ S[I]; I outside 1..Length(S) raises 'Out of string range' (erCustomError). }
function StrGet(const S: string; I: LongInt): Char;
function StrGet2(const S: string; I: LongInt): Char;
{ S[I] := C; I outside 1..Length(S) raises 'Out of string range'. }
procedure StrSet(C: Char; I: LongInt; var S: string);
function WStrGet(const S: UnicodeString; I: LongInt): WideChar;
procedure WStrSet(C: WideChar; I: LongInt; var S: UnicodeString); overload;
procedure WStrSet(C: WideChar; I: LongInt; var S: WideString); overload;
{ S padded to I characters with spaces on the left / on the right / with '0' on the left;
  never shortened. }
function PadL(const S: string; I: LongInt): string;
function PadR(const S: string; I: LongInt): string;
function PadZ(const S: string; I: LongInt): string;
{ I copies of C. }
function Replicate(C: Char; I: LongInt): string;
function Int64ToStr(I: Int64): string;

{ --- PascalScript's arrays and variants -------------------------------------------------------- }

{ The number of elements of a static or dynamic array of these element types. }
function GetArrayLength(const Arr: array of Double): LongInt; overload;
function GetArrayLength(const Arr: array of Single): LongInt; overload;
function GetArrayLength(const Arr: array of LongInt): LongInt; overload;
function GetArrayLength(const Arr: array of Int64): LongInt; overload;
function GetArrayLength(const Arr: array of Word): LongInt; overload;
function GetArrayLength(const Arr: array of Byte): LongInt; overload;
function GetArrayLength(const Arr: array of Boolean): LongInt; overload;
function GetArrayLength(const Arr: array of Char): LongInt; overload;
function GetArrayLength(const Arr: array of string): LongInt; overload;
function GetArrayLength(const Arr: array of Variant): LongInt; overload;
function GetArrayLength(const Arr: array of TPoint3D): LongInt; overload;
{ A dynamic array of these element types resized to Count elements (new ones zero). }
procedure SetArrayLength(var Arr: TDoubleDynArray; Count: LongInt); overload;
procedure SetArrayLength(var Arr: TSingleDynArray; Count: LongInt); overload;
procedure SetArrayLength(var Arr: TIntegerDynArray; Count: LongInt); overload;
procedure SetArrayLength(var Arr: TInt64DynArray; Count: LongInt); overload;
procedure SetArrayLength(var Arr: TWordDynArray; Count: LongInt); overload;
procedure SetArrayLength(var Arr: TByteDynArray; Count: LongInt); overload;
procedure SetArrayLength(var Arr: TBooleanDynArray; Count: LongInt); overload;
procedure SetArrayLength(var Arr: TStringDynArray; Count: LongInt); overload;
procedure SetArrayLength(var Arr: TVariantArray; Count: LongInt); overload;
{ Element I of a one-dimensional variant array, and its assignment (S[I] := C). }
function VarArrayGet(const S: Variant; I: LongInt): Variant;
procedure VarArraySet(const C: Variant; I: LongInt; var S: Variant);

{ --- PascalScript's exceptions ---------------------------------------------------------------- }

{ Raises the script exception Ex with Param (nothing for ErNoError); uncaught, its message is
  ExceptionToString(Ex, Param), as SimTwo reports it. }
procedure RaiseException(Ex: TIFException; Param: string);
{ Inside an except block: raises the exception being handled again; elsewhere nothing. }
procedure RaiseLastException;
{ Inside an except block: the handled exception's code and parameter (a RaiseException's own;
  a division by zero ErDivideByZero, other floating-point errors ErMathError, a range check
  ErOutOfRange, any other Exception erException with its message). Elsewhere ErNoError, ''. }
function ExceptionType: TIFException;
function ExceptionParam: string;
{ Always 0: SimTwo's script procedure number and byte-code position have no counterpart. }
function ExceptionProc: LongWord;
function ExceptionPos: LongWord;
{ PascalScript's message for an error code: erCustomError gives Param itself, erException
  'Exception: ' + Param, ErDivideByZero 'divide by Zero', ... }
function ExceptionToString(er: TIFException; Param: string): string;

implementation

uses
  Math;

const
  PiD: Double = Pi;
  TwoPiD: Double = 2 * Pi;
  OutOfStringRange = 'Out of string range';

type
  { What RaiseException raises: PascalScript's code and parameter. }
  EScriptError = class(Exception)
    Code: TIFException;
    Param: string;
  end;

{ --- Utils.pas ------------------------------------------------------------------------------- }

{ Utils' FMod: Frac(x / d) * d, in Double as SimTwo's 64-bit build computes it (Frac here
  would work in Extended on x86-64 Linux). The sign follows x. }
function FMod(x, d: Double): Double;
var
  q, f: Double;
begin
  q := x / d;
  f := q - Int(q);
  Result := f * d;
end;

function NormalizeAngle(ang: Double): Double;
var
  a: Double;
begin
  a := FMod(ang + PiD, TwoPiD);
  if a < 0 then
    Result := a + PiD
  else
    Result := a - PiD;
end;

function DiffAngle(a1: Double; a2: Double): Double;
begin
  Result := a1 - a2;
  if Result < 0 then
  begin
    Result := -FMod(-Result, TwoPiD);
    if Result < -PiD then
      Result := Result + TwoPiD;
  end
  else
  begin
    Result := FMod(Result, TwoPiD);
    if Result > PiD then
      Result := Result - TwoPiD;
  end;
end;

function Dist(x: Double; y: Double): Double; begin Result := Sqrt(x * x + y * y); end;

function ATan2(y: Double; x: Double): Double;
begin
  if (Abs(x) < 1e-10) and (Abs(y) < 1e-10) then
    Exit(0.0);
  // the quotient is taken with the larger coordinate below, as Utils does
  if Abs(x) > Abs(y) then
  begin
    Result := ArcTan(y / x);
    if x < 0 then
    begin
      Result := Result + PiD;
      if Result > PiD then
        Result := Result - TwoPiD;
    end;
  end
  else if y < 0 then
    Result := ArcTan(-x / y) - PiD / 2
  else
    Result := ArcTan(-x / y) + PiD / 2;
end;

function Clamp1(v: Double): Double; begin Result := Max(-1.0, Min(1.0, v)); end;

function ACos2(y: Double; x: Double): Double;
begin
  Result := ArcCos(Clamp1(x));
  if y < 0 then Result := -Result;
end;

function ASin2(y: Double; x: Double): Double;
begin
  Result := ArcSin(Clamp1(y));
  if x < 0 then
    if y > 0 then
      Result := PiD + Result
    else
      Result := -PiD + Result;
end;

function Sign(a: Double): Double;
begin
  if a < 0 then Result := -1 else Result := 1;
end;

function Sat(a: Double; limit: Double): Double;
begin
  Result := a;
  if Result > limit then Result := limit;
  if Result < -limit then Result := -limit;
end;

function Deg(angle: Double): Double; begin Result := angle * (180 / PiD); end;
function Rad(angle: Double): Double; begin Result := angle * (PiD / 180); end;

procedure Rotate(vx, vy, teta: Double; out rx, ry: Double);
var
  c, s: Double;
begin
  c := Cos(teta);
  s := Sin(teta);
  rx := vx * c - vy * s;
  ry := vx * s + vy * c;
end;

function TranslateAndRotate(var rx: Double; var ry: Double; px: Double; py: Double; tx: Double;
  ty: Double; teta: Double): Double;
begin
  Rotate(px + tx, py + ty, teta, rx, ry);
  Result := 0;
end;

function RotateAndTranslate(var rx: Double; var ry: Double; px: Double; py: Double; tx: Double;
  ty: Double; teta: Double): Double;
var
  vx, vy: Double;
begin
  Rotate(px, py, teta, vx, vy);
  rx := vx + tx;
  ry := vy + ty;
  Result := 0;
end;

function RotateAroundPoint(var rx: Double; var ry: Double; px: Double; py: Double; cx: Double;
  cy: Double; teta: Double): Double;
var
  vx, vy: Double;
begin
  Rotate(px - cx, py - cy, teta, vx, vy);
  rx := vx + cx;
  ry := vy + cy;
  Result := 0;
end;

function FloatAsInteger(X: Single): LongInt; begin Move(X, Result, SizeOf(Result)); end;
function IntegerAsFloat(X: LongInt): Single; begin Move(X, Result, SizeOf(Result)); end;
function RGBToColor(R: Byte; G: Byte; B: Byte): LongInt;
begin Result := R or (G shl 8) or (B shl 16); end;

{ --- strings --------------------------------------------------------------------------------- }

procedure ScriptError(code: TIFException; const param: string);
var
  e: EScriptError;
begin
  e := EScriptError.Create(ExceptionToString(code, param));
  e.Code := code;
  e.Param := param;
  raise e;
end;

procedure CheckIndex(I, len: LongInt);
begin
  if (I < 1) or (I > len) then
    ScriptError(erCustomError, OutOfStringRange);
end;

function StrGet(const S: string; I: LongInt): Char;
begin
  CheckIndex(I, Length(S));
  Result := S[I];
end;

function StrGet2(const S: string; I: LongInt): Char; begin Result := StrGet(S, I); end;

procedure StrSet(C: Char; I: LongInt; var S: string);
begin
  CheckIndex(I, Length(S));
  S[I] := C;
end;

function WStrGet(const S: UnicodeString; I: LongInt): WideChar;
begin
  CheckIndex(I, Length(S));
  Result := S[I];
end;

procedure WStrSet(C: WideChar; I: LongInt; var S: UnicodeString);
begin
  CheckIndex(I, Length(S));
  S[I] := C;
end;

procedure WStrSet(C: WideChar; I: LongInt; var S: WideString);
begin
  CheckIndex(I, Length(S));
  S[I] := C;
end;

function PadL(const S: string; I: LongInt): string;
begin Result := StringOfChar(' ', I - Length(S)) + S; end;
function PadR(const S: string; I: LongInt): string;
begin Result := S + StringOfChar(' ', I - Length(S)); end;
function PadZ(const S: string; I: LongInt): string;
begin Result := StringOfChar('0', I - Length(S)) + S; end;
function Replicate(C: Char; I: LongInt): string; begin Result := StringOfChar(C, I); end;
function Int64ToStr(I: Int64): string; begin Result := IntToStr(I); end;

{ --- arrays and variants ---------------------------------------------------------------------- }

function GetArrayLength(const Arr: array of Double): LongInt; begin Result := Length(Arr); end;
function GetArrayLength(const Arr: array of Single): LongInt; begin Result := Length(Arr); end;
function GetArrayLength(const Arr: array of LongInt): LongInt; begin Result := Length(Arr); end;
function GetArrayLength(const Arr: array of Int64): LongInt; begin Result := Length(Arr); end;
function GetArrayLength(const Arr: array of Word): LongInt; begin Result := Length(Arr); end;
function GetArrayLength(const Arr: array of Byte): LongInt; begin Result := Length(Arr); end;
function GetArrayLength(const Arr: array of Boolean): LongInt; begin Result := Length(Arr); end;
function GetArrayLength(const Arr: array of Char): LongInt; begin Result := Length(Arr); end;
function GetArrayLength(const Arr: array of string): LongInt; begin Result := Length(Arr); end;
function GetArrayLength(const Arr: array of Variant): LongInt; begin Result := Length(Arr); end;
function GetArrayLength(const Arr: array of TPoint3D): LongInt; begin Result := Length(Arr); end;
procedure SetArrayLength(var Arr: TDoubleDynArray; Count: LongInt);
begin SetLength(Arr, Count); end;
procedure SetArrayLength(var Arr: TSingleDynArray; Count: LongInt);
begin SetLength(Arr, Count); end;
procedure SetArrayLength(var Arr: TIntegerDynArray; Count: LongInt);
begin SetLength(Arr, Count); end;
procedure SetArrayLength(var Arr: TInt64DynArray; Count: LongInt); begin SetLength(Arr, Count); end;
procedure SetArrayLength(var Arr: TWordDynArray; Count: LongInt); begin SetLength(Arr, Count); end;
procedure SetArrayLength(var Arr: TByteDynArray; Count: LongInt); begin SetLength(Arr, Count); end;
procedure SetArrayLength(var Arr: TBooleanDynArray; Count: LongInt);
begin SetLength(Arr, Count); end;
procedure SetArrayLength(var Arr: TStringDynArray; Count: LongInt);
begin SetLength(Arr, Count); end;
procedure SetArrayLength(var Arr: TVariantArray; Count: LongInt); begin SetLength(Arr, Count); end;
function VarArrayGet(const S: Variant; I: LongInt): Variant;
begin Result := System.VarArrayGet(S, [I]); end;
procedure VarArraySet(const C: Variant; I: LongInt; var S: Variant);
begin System.VarArrayPut(S, C, [I]); end;

{ --- exceptions ------------------------------------------------------------------------------ }

{ The PascalScript code and parameter of the exception being handled (nil: none). }
procedure Classify(obj: TObject; out code: TIFException; out param: string);
begin
  param := '';
  if obj = nil then
    code := ErNoError
  else if obj is EScriptError then
  begin
    code := EScriptError(obj).Code;
    param := EScriptError(obj).Param;
    Exit;
  end
  else if (obj is EDivByZero) or (obj is EZeroDivide) then
    code := ErDivideByZero
  else if obj is EMathError then
    code := ErMathError
  else if obj is ERangeError then
    code := ErOutOfRange
  else if obj is EAccessViolation then
    code := erNullPointerException
  else if obj is EOutOfMemory then
    code := erOutOfMemory
  else
    code := erException;
  // PascalScript passes the message of these three on; an out-of-range index has none
  if (code in [ErDivideByZero, ErMathError, erException]) and (obj is Exception) then
    param := Exception(obj).Message;
end;

procedure RaiseException(Ex: TIFException; Param: string);
begin
  if Ex <> ErNoError then
    ScriptError(Ex, Param);
end;

procedure RaiseLastException;
begin
  // taking the object out of the handler keeps the handler from freeing it as we re-raise it
  if ExceptObject <> nil then
    raise TObject(AcquireExceptionObject);
end;

function ExceptionType: TIFException;
var
  param: string;
begin
  Classify(ExceptObject, Result, param);
end;

function ExceptionParam: string;
var
  code: TIFException;
begin
  Classify(ExceptObject, code, Result);
end;

function ExceptionProc: LongWord; begin Result := 0; end;
function ExceptionPos: LongWord; begin Result := 0; end;

{ Param up to its first control character, as PascalScript quotes an import name. }
function SafeStr(const s: string): string;
var
  i: LongInt;
begin
  for i := 1 to Length(s) do
    if s[i] < ' ' then
      Exit(Copy(s, 1, i - 1));
  Result := s;
end;

function ExceptionToString(er: TIFException; Param: string): string;
const
  Plain: array[TIFException] of string = ('No Error', '', 'Invalid Type', 'Internal error',
    'Invalid Header', 'Invalid Opcode', 'Invalid Opcode Parameter', 'no Main Proc',
    'Out of Global Vars range', 'Out of Proc Range', 'Out Of Range', 'Out Of Stack Range',
    'Type Mismatch', 'Unexpected End Of File', 'Version error', 'divide by Zero',
    'Math error', 'Could not call proc', 'Out of Record Fields Range', 'Out Of Memory', '',
    'Null Pointer Exception', 'Null variant error', 'Interface not supported', '');
begin
  case er of
    erCannotImport: Result := 'Cannot Import ' + SafeStr(Param);
    erException: Result := 'Exception: ' + Param;
    erCustomError: Result := Param;
    erCouldNotCallProc:
      begin
        Result := Plain[er];
        if Param <> '' then
          Result := Result + ' (' + Param + ')';
      end;
  else
    Result := Plain[er];
  end;
end;

end.
