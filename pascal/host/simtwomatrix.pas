{ SimTwo's matrix library (its dynmatrix unit, as registered for scripts by uPSI_dynmatrix) and
  BiLinInterp, for the headless host, with SimTwo's names, declarations and meanings.

  A Matrix is SimTwo's record: row-major values in a dynamic array and the two sizes. Assigning
  a Matrix shares the array (Pascal's dynamic arrays are reference counted), and every SimTwo
  routine that writes into a var Matrix first makes the array its own (SetLength), so
  "B := A; Msetv(B, 0, 0, 1)" leaves A as it was - except ArrayToMatrix, which, as SimTwo's,
  writes into the shared array. Indices are 0-based. Errors raise an Exception with SimTwo's
  message; where SimTwo's own code runs past an empty matrix (loops "0 to count - 1" over a
  LongWord count of 0), this unit raises an EAccessViolation naming the routine instead.

  Only SimTwo's names are in the interface (a tool reads it to learn what SimTwo registers),
  then the two helpers the host uses to pass matrices to and from Python. }
unit simtwomatrix;

{$mode delphi}{$H+}

interface

type
  Matrix = record
    data: array of Double;
    rows: LongWord;
    cols: LongWord;
  end;

procedure MInit(var Mat: Matrix; newrows: LongWord; newcols: LongWord);
procedure MTestData(const Mat: Matrix; out NRows: LongWord; out NCols: LongWord);
procedure MSetSize(var Mat: Matrix; newrows: LongWord; newcols: LongWord);
procedure Msetv(var Mat: Matrix; r: LongWord; c: LongWord; v: Double);
function Mgetv(const Mat: Matrix; r: LongWord; c: LongWord): Double;
procedure MUsetv(var Mat: Matrix; r: LongWord; c: LongWord; v: Double);
function MUgetv(const Mat: Matrix; r: LongWord; c: LongWord): Double;
function MIsGood(const Mat: Matrix): Boolean;
function MNumCols(const Mat: Matrix): LongWord;
function MNumRows(const Mat: Matrix): LongWord;
function Mzeros(numrows: LongWord; numcols: LongWord): Matrix;
function Meye(n: LongWord): Matrix;
function Mrandom(numrows: LongWord; numcols: LongWord): Matrix;
function Minc(numrows: LongWord; numcols: LongWord): Matrix;
procedure ArrayToMatrix(var M: Matrix; const D: array of Double);
function Madd(const A: Matrix; const B: Matrix): Matrix;
function MaddReal(const A: Matrix; k: Double): Matrix;
function Mneg(const A: Matrix): Matrix;
function Msub(const A: Matrix; const B: Matrix): Matrix;
function MsubReal(const A: Matrix; k: Double): Matrix;
function MmultReal(const A: Matrix; k: Double): Matrix;
function Mmult(const A: Matrix; const B: Matrix): Matrix;
function MPower(const M: Matrix; const n: LongInt): Matrix;
function Mtran(const M: Matrix): Matrix;
function Minv(const M: Matrix): Matrix;
function Minv_fast(const M: Matrix): Matrix;
function MelementMult(const A: Matrix; const B: Matrix): Matrix;
function Mmin(const M: Matrix): Double;
function Mmax(const M: Matrix): Double;
function MmaxAbs(const M: Matrix): Double;
function MallNorm(const M: Matrix): Double;
function MHflip(const M: Matrix): Matrix;
function MConv(const A: Matrix; const B: Matrix): Matrix;
function MCrop(const M: Matrix; uprow: LongWord; leftcol: LongWord; downrow: LongWord; rightcol: LongWord): Matrix;
function MOneCol(const M: Matrix; col: LongWord): Matrix;
function MOneRow(const M: Matrix; row: LongWord): Matrix;
function MStamp(const M: Matrix; const S: Matrix; drow: LongWord; dcol: LongWord): Matrix;
function MStampCol(const M: Matrix; const S: Matrix; col: LongWord): Matrix;
function MStampRow(const M: Matrix; const S: Matrix; row: LongWord): Matrix;
function MColsum(const M: Matrix): Matrix;
function MRowsum(const M: Matrix): Matrix;
function Mload(const fname: string): Matrix;
procedure Msave(M: Matrix; const fname: string);
function BiLinInterp(Surf: Matrix; xmin: Double; xmax: Double; ymin: Double; ymax: Double; x: Double; y: Double): Double;

{ host wire helpers }
function NumberToWire(v: Double): string;
function WireNumber(const t: string): Double;
function MatrixToWire(const M: Matrix): string;
function MatrixFromWire(const s: string): Matrix;

implementation

uses
  SysUtils, Math;

const
  BadIndex = 'Invalid (row,col) value. Matrix is (%d,%d), element required is (%d,%d)';
  BadPair = 'Cannot %s matrix (%d,%d) with matrix (%d,%d)';
  BadRowsCols = 'Invalid number of rows/cols:';
  Singular = 'Singular matrix: Pivot is ';
  // Minv_fast's pivot threshold (absolute); Minv's is 1e-15 of the largest |element|.
  FastZero = 1e-10;

type
  TElementOp = function(a, b: Double): Double;

{ --- helpers ------------------------------------------------------------------------------ }

function Elements(const M: Matrix): Int64;
begin
  Result := Int64(M.rows) * M.cols;
end;

function Blank(rows, cols: LongWord): Matrix;
var
  R: Matrix;  // a fresh local: a function result may alias the caller's old matrix
  i: Integer;
begin
  R.rows := rows;
  R.cols := cols;
  SetLength(R.data, Elements(R));
  for i := 0 to High(R.data) do
    R.data[i] := 0;
  Result := R;
end;

procedure NeedElements(const M: Matrix; const fn: string);
begin
  // SimTwo's loops over a matrix without elements read or write past its data.
  if (Elements(M) = 0) or (Length(M.data) < Elements(M)) then
    raise EAccessViolation.CreateFmt('Access violation: SimTwo''s %s runs past the data ' +
      'of a matrix (%d,%d) holding %d values', [fn, M.rows, M.cols, Length(M.data)]);
end;

procedure NeedSameSize(const A, B: Matrix; const verb: string);
begin
  if (A.rows <> B.rows) or (A.cols <> B.cols) then
    raise Exception.CreateFmt(BadPair, [verb, A.rows, A.cols, B.rows, B.cols]);
end;

function At(const M: Matrix; r, c: Int64): Double;
begin
  if (r < 0) or (c < 0) or (r >= M.rows) or (c >= M.cols) then
    raise Exception.CreateFmt(BadIndex, [M.rows, M.cols, r, c]);
  Result := M.data[c + r * M.cols];
end;

function OpAdd(a, b: Double): Double; begin Result := a + b; end;
function OpSub(a, b: Double): Double; begin Result := a - b; end;
function OpMul(a, b: Double): Double; begin Result := a * b; end;
function OpNeg(a, b: Double): Double; begin Result := -a; end;

// R(i) := op(A(i), B(i)), both of A's size
function EachPair(const A, B: Matrix; op: TElementOp; const fn: string): Matrix;
var
  i: Integer;
begin
  NeedElements(A, fn);
  NeedElements(B, fn);
  Result := Blank(A.rows, A.cols);
  for i := 0 to Elements(A) - 1 do
    Result.data[i] := op(A.data[i], B.data[i]);
end;

// R(i) := op(A(i), k)
function EachWith(const A: Matrix; k: Double; op: TElementOp; const fn: string): Matrix;
var
  i: Integer;
begin
  NeedElements(A, fn);
  Result := Blank(A.rows, A.cols);
  for i := 0 to Elements(A) - 1 do
    Result.data[i] := op(A.data[i], k);
end;

procedure SwapRows(var a: array of Double; n, r1, r2: Integer);
var
  j: Integer;
  t: Double;
begin
  if r1 = r2 then
    Exit;
  for j := 0 to n - 1 do
  begin
    t := a[r1 * n + j];
    a[r1 * n + j] := a[r2 * n + j];
    a[r2 * n + j] := t;
  end;
end;

procedure SwapCols(var a: array of Double; n, c1, c2: Integer);
var
  i: Integer;
  t: Double;
begin
  if c1 = c2 then
    Exit;
  for i := 0 to n - 1 do
  begin
    t := a[i * n + c1];
    a[i * n + c1] := a[i * n + c2];
    a[i * n + c2] := t;
  end;
end;

{ --- sizes and elements ------------------------------------------------------------------- }

procedure MInit(var Mat: Matrix; newrows: LongWord; newcols: LongWord);
begin
  // SimTwo's SetLength keeps the leading values (in row-major order) and makes the array
  // this matrix's own; only new elements are zero.
  Mat.rows := newrows;
  Mat.cols := newcols;
  SetLength(Mat.data, Elements(Mat));
end;

procedure MSetSize(var Mat: Matrix; newrows: LongWord; newcols: LongWord);
begin
  MInit(Mat, newrows, newcols);
end;

procedure MTestData(const Mat: Matrix; out NRows: LongWord; out NCols: LongWord);
begin
  NRows := Mat.rows;
  NCols := Mat.cols;
  if Mat.data = nil then
    raise Exception.Create('Invalid matrix: nil data');
  if Mat.rows = 0 then
    raise Exception.Create('Invalid number of rows:' + IntToStr(Mat.rows));
  if Mat.cols = 0 then
    raise Exception.Create('Invalid number of columns:' + IntToStr(Mat.cols));
  // SimTwo compares the element count with rows * cols * SizeOf(Double) (a byte count), so
  // every matrix that has elements fails this test in SimTwo too.
  if Length(Mat.data) <> Elements(Mat) * SizeOf(Double) then
    raise Exception.Create('Invalid matrix: incompatible data size');
end;

function MIsGood(const Mat: Matrix): Boolean;
begin
  // The same byte-count comparison as MTestData: False for every matrix, as in SimTwo.
  Result := (Mat.data <> nil) and (Mat.rows > 0) and (Mat.cols > 0) and
    (Length(Mat.data) = Elements(Mat) * SizeOf(Double));
end;

function MNumCols(const Mat: Matrix): LongWord;
begin
  Result := Mat.cols;
end;

function MNumRows(const Mat: Matrix): LongWord;
begin
  Result := Mat.rows;
end;

procedure Msetv(var Mat: Matrix; r: LongWord; c: LongWord; v: Double);
begin
  SetLength(Mat.data, Elements(Mat));  // make the array this matrix's own, as SimTwo does
  if (r >= Mat.rows) or (c >= Mat.cols) then
    raise Exception.CreateFmt(BadIndex, [Mat.rows, Mat.cols, r, c]);
  Mat.data[c + r * Mat.cols] := v;
end;

function Mgetv(const Mat: Matrix; r: LongWord; c: LongWord): Double;
begin
  Result := At(Mat, r, c);
end;

procedure MUsetv(var Mat: Matrix; r: LongWord; c: LongWord; v: Double);
begin
  SetLength(Mat.data, Elements(Mat));
  if (r < Mat.rows) and (c < Mat.cols) then
    Mat.data[c + r * Mat.cols] := v;
end;

function MUgetv(const Mat: Matrix; r: LongWord; c: LongWord): Double;
begin
  if (r < Mat.rows) and (c < Mat.cols) then
    Result := Mat.data[c + r * Mat.cols]
  else
    Result := 0;
end;

{ --- new matrices ------------------------------------------------------------------------- }

function Mzeros(numrows: LongWord; numcols: LongWord): Matrix;
begin
  Result := Blank(numrows, numcols);
end;

function Meye(n: LongWord): Matrix;
var
  i: Integer;
begin
  Result := Blank(n, n);
  NeedElements(Result, 'Meye');
  for i := 0 to n - 1 do
    Result.data[i * (n + 1)] := 1;
end;

function Mrandom(numrows: LongWord; numcols: LongWord): Matrix;
var
  i: Integer;
begin
  Result := Blank(numrows, numcols);
  NeedElements(Result, 'Mrandom');
  for i := 0 to High(Result.data) do
    Result.data[i] := Random;
end;

function Minc(numrows: LongWord; numcols: LongWord): Matrix;
var
  i: Integer;
begin
  Result := Blank(numrows, numcols);
  NeedElements(Result, 'Minc');
  for i := 0 to High(Result.data) do
    Result.data[i] := i;
end;

procedure ArrayToMatrix(var M: Matrix; const D: array of Double);
var
  i: Integer;
begin
  if Elements(M) <> Length(D) then
    raise Exception.Create('Const Array size does not match Matrix size');
  NeedElements(M, 'ArrayToMatrix');
  // No SetLength first: as in SimTwo, a matrix sharing the array sees the new values too.
  for i := 0 to High(D) do
    M.data[i] := D[i];
end;

{ --- arithmetic --------------------------------------------------------------------------- }

function Madd(const A: Matrix; const B: Matrix): Matrix;
begin
  NeedSameSize(A, B, 'add');
  Result := EachPair(A, B, OpAdd, 'Madd');
end;

function MaddReal(const A: Matrix; k: Double): Matrix;
begin
  Result := EachWith(A, k, OpAdd, 'MaddReal');
end;

function Mneg(const A: Matrix): Matrix;
begin
  Result := EachWith(A, 0, OpNeg, 'Mneg');
end;

function Msub(const A: Matrix; const B: Matrix): Matrix;
begin
  NeedSameSize(A, B, 'subtract');
  Result := EachPair(A, B, OpSub, 'Msub');
end;

function MsubReal(const A: Matrix; k: Double): Matrix;
begin
  Result := EachWith(A, k, OpSub, 'MsubReal');
end;

function MmultReal(const A: Matrix; k: Double): Matrix;
begin
  Result := EachWith(A, k, OpMul, 'MmultReal');
end;

function MelementMult(const A: Matrix; const B: Matrix): Matrix;
begin
  NeedSameSize(A, B, 'Element-wise mutiply');  // SimTwo's spelling
  Result := EachPair(A, B, OpMul, 'MelementMult');
end;

function Mmult(const A: Matrix; const B: Matrix): Matrix;
var
  r, c, i: Integer;
  sum: Double;
begin
  if A.cols <> B.rows then
    raise Exception.CreateFmt(BadPair, ['multiply', A.rows, A.cols, B.rows, B.cols]);
  NeedElements(A, 'Mmult');
  NeedElements(B, 'Mmult');
  Result := Blank(A.rows, B.cols);
  for r := 0 to A.rows - 1 do
    for c := 0 to B.cols - 1 do
    begin
      sum := 0;
      for i := 0 to A.cols - 1 do
        sum := sum + A.data[r * A.cols + i] * B.data[i * B.cols + c];
      Result.data[r * B.cols + c] := sum;
    end;
end;

function MPower(const M: Matrix; const n: LongInt): Matrix;
var
  square: Matrix;
  rest: LongInt;
begin
  if n < 0 then
    Exit(MPower(Minv(M), -n));
  if n = 0 then
    Exit(Meye(0));  // SimTwo's MPower(M, 0) returns Meye(0), which fails (see Meye)
  Result := M;
  // Square-and-multiply, in SimTwo's order: the product so far times the current square.
  square := M;
  rest := n - 1;
  while rest >= 1 do
  begin
    if Odd(rest) then
      Result := Mmult(Result, square);
    rest := rest div 2;
    square := Mmult(square, square);
  end;
end;

function Mtran(const M: Matrix): Matrix;
var
  r, c: Integer;
begin
  NeedElements(M, 'Mtran');
  Result := Blank(M.cols, M.rows);
  for r := 0 to M.rows - 1 do
    for c := 0 to M.cols - 1 do
      Result.data[c * M.rows + r] := M.data[r * M.cols + c];
end;

{ --- inverses ----------------------------------------------------------------------------- }

// Gauss-Jordan with full pivoting. A pivot smaller than 1e-15 of the largest |element| of M
// is singular (SimTwo's test and message); a zero matrix passes that test, as in SimTwo.
function Minv(const M: Matrix): Matrix;
var
  n, k, i, j, p, q: Integer;
  a: array of Double;
  movedCol: array of Integer;
  eps, best, pivot, f: Double;
begin
  if M.rows <> M.cols then
    raise Exception.Create('Cannot invert non-square matrix');
  NeedElements(M, 'Minv');
  n := M.rows;
  a := Copy(M.data, 0, n * n);
  Result := Meye(n);
  SetLength(movedCol, n);
  eps := 0;
  for i := 0 to n * n - 1 do
    eps := Max(eps, Abs(a[i]));
  eps := eps * 1e-15;
  for k := 0 to n - 1 do
  begin
    // the largest |element| of the rows and columns not yet reduced; the first one met
    // (row by row, from (k,k)) wins a tie
    p := k;
    q := k;
    best := Abs(a[k * n + k]);
    for i := k to n - 1 do
      for j := k to n - 1 do
        if Abs(a[i * n + j]) > best then
        begin
          p := i;
          q := j;
          best := Abs(a[i * n + j]);
        end;
    pivot := a[p * n + q];
    if Abs(pivot) < eps then
      raise Exception.CreateFmt(Singular + '%g, max element = %g', [pivot, eps]);
    SwapRows(a, n, k, p);
    SwapRows(Result.data, n, k, p);
    SwapCols(a, n, k, q);
    movedCol[k] := q;
    f := 1 / pivot;
    for j := 0 to n - 1 do
    begin
      a[k * n + j] := a[k * n + j] * f;
      Result.data[k * n + j] := Result.data[k * n + j] * f;
    end;
    for i := 0 to n - 1 do
      if i <> k then
      begin
        f := a[i * n + k];
        for j := 0 to n - 1 do
        begin
          a[i * n + j] := a[i * n + j] - f * a[k * n + j];
          Result.data[i * n + j] := Result.data[i * n + j] - f * Result.data[k * n + j];
        end;
      end;
  end;
  // The column swaps made the inverse of M·P; M's inverse is P times it: undo them as row
  // swaps, last first.
  for k := n - 1 downto 0 do
    SwapRows(Result.data, n, k, movedCol[k]);
end;

// Gauss-Jordan with partial (row) pivoting, rows scaled at the end; a pivot under 1e-10 in
// magnitude is singular.
function Minv_fast(const M: Matrix): Matrix;
var
  n, c, r, k, p, j: Integer;
  a: array of Double;
  best, pivot, f: Double;
begin
  if M.rows <> M.cols then
    raise Exception.Create('Cannot invert non-square matrix');
  NeedElements(M, 'Minv_fast');
  n := M.rows;
  a := Copy(M.data, 0, n * n);
  Result := Meye(n);
  for c := 0 to n - 1 do
  begin
    p := c;
    best := Abs(a[c * n + c]);
    for k := c + 1 to n - 1 do
      if Abs(a[k * n + c]) > best then
      begin
        p := k;
        best := Abs(a[k * n + c]);
      end;
    pivot := a[p * n + c];
    if Abs(pivot) < FastZero then
      raise Exception.Create(Singular + FloatToStr(pivot));
    SwapRows(a, n, c, p);
    SwapRows(Result.data, n, c, p);
    for r := 0 to n - 1 do
      if r <> c then
      begin
        f := -a[r * n + c] / pivot;
        for j := 0 to n - 1 do
          Result.data[r * n + j] := Result.data[r * n + j] + f * Result.data[c * n + j];
        for j := c + 1 to n - 1 do
          a[r * n + j] := a[r * n + j] + f * a[c * n + j];
        a[r * n + c] := 0;
      end;
  end;
  for r := 0 to n - 1 do
  begin
    pivot := a[r * n + r];
    if Abs(pivot) < FastZero then
      raise Exception.Create('Singular matrix: Pivot has been ' + FloatToStr(pivot));
    f := 1 / pivot;
    for j := 0 to n - 1 do
      Result.data[r * n + j] := Result.data[r * n + j] * f;
  end;
end;

{ --- reductions --------------------------------------------------------------------------- }

function Mmin(const M: Matrix): Double;
var
  i: Integer;
begin
  NeedElements(M, 'Mmin');
  Result := M.data[0];
  for i := 1 to Elements(M) - 1 do
    if M.data[i] < Result then
      Result := M.data[i];
end;

function Mmax(const M: Matrix): Double;
var
  i: Integer;
begin
  NeedElements(M, 'Mmax');
  Result := M.data[0];
  for i := 1 to Elements(M) - 1 do
    if M.data[i] > Result then
      Result := M.data[i];
end;

function MmaxAbs(const M: Matrix): Double;
var
  i: Integer;
begin
  NeedElements(M, 'MmaxAbs');
  Result := Abs(M.data[0]);
  for i := 1 to Elements(M) - 1 do
    if Abs(M.data[i]) > Result then
      Result := Abs(M.data[i]);
end;

// the Frobenius norm: the square root of the sum of the squares of all elements
function MallNorm(const M: Matrix): Double;
var
  i: Integer;
  sum: Double;
begin
  NeedElements(M, 'MallNorm');
  sum := 0;
  for i := 0 to Elements(M) - 1 do
    sum := sum + Sqr(M.data[i]);
  Result := Sqrt(sum);
end;

function MColsum(const M: Matrix): Matrix;
var
  r, c: Integer;
begin
  NeedElements(M, 'MColsum');
  Result := Blank(1, M.cols);
  for c := 0 to M.cols - 1 do
    for r := 0 to M.rows - 1 do
      Result.data[c] := Result.data[c] + M.data[r * M.cols + c];
end;

function MRowsum(const M: Matrix): Matrix;
var
  r, c: Integer;
begin
  NeedElements(M, 'MRowsum');
  Result := Blank(M.rows, 1);
  for r := 0 to M.rows - 1 do
    for c := 0 to M.cols - 1 do
      Result.data[r] := Result.data[r] + M.data[r * M.cols + c];
end;

{ --- rearranging -------------------------------------------------------------------------- }

// SimTwo's MHflip reverses each row but steps through the result with M.rows as its row
// length: right for square matrices and single rows, scrambled when rows < cols, and past the
// end of the result when rows > cols (raised here).
function MHflip(const M: Matrix): Matrix;
var
  r, c: Integer;
  last: Int64;
begin
  NeedElements(M, 'MHflip');
  last := Int64(M.cols) - 1 + (Int64(M.rows) - 1) * M.rows;
  if last >= Elements(M) then
    raise EAccessViolation.CreateFmt('Access violation: SimTwo''s MHflip writes past the ' +
      'end of a matrix (%d,%d) with more rows than columns', [M.rows, M.cols]);
  Result := Blank(M.rows, M.cols);
  for r := 0 to M.rows - 1 do
    for c := 0 to M.cols - 1 do
      Result.data[c + r * M.rows] := M.data[(M.cols - 1 - c) + r * M.cols];
end;

// Each row of A convolved with each row of B: row ar * B.rows + br of the result is the full
// 1-D convolution of A's row ar with B's row br (A.cols + B.cols - 1 values).
function MConv(const A: Matrix; const B: Matrix): Matrix;
var
  ar, br, ac, bc, r, w: Integer;
begin
  NeedElements(A, 'MConv');
  NeedElements(B, 'MConv');
  w := A.cols + B.cols - 1;
  Result := Blank(A.rows * B.rows, w);
  for ar := 0 to A.rows - 1 do
    for br := 0 to B.rows - 1 do
    begin
      r := ar * B.rows + br;
      for ac := 0 to A.cols - 1 do
        for bc := 0 to B.cols - 1 do
          Result.data[r * w + ac + bc] := Result.data[r * w + ac + bc] +
            A.data[ar * A.cols + ac] * B.data[br * B.cols + bc];
    end;
end;

// MCrop with SimTwo's checks; bounds are Int64 so that MOneCol/MOneRow of an empty matrix
// (SimTwo passes M.rows - 1 = -1, a LongWord 4294967295) take the same path.
function CropRange(const M: Matrix; up, left, down, right: Int64): Matrix;
var
  nr, nc: Int64;
  r, c: Integer;
begin
  down := down and $FFFFFFFF;
  right := right and $FFFFFFFF;
  nr := (down - up + 1) and $FFFFFFFF;  // SimTwo's sizes are LongWords
  nc := (right - left + 1) and $FFFFFFFF;
  if (nr = 0) or (nc = 0) or (down < up) or (right < left) then
    raise Exception.Create(BadRowsCols + IntToStr(nr) + '/' + IntToStr(nc));
  if (down > Int64(M.rows) - 1) or (right > Int64(M.cols) - 1) then
    raise Exception.Create(BadRowsCols + IntToStr(down) + '/' + IntToStr(right));
  Result := Blank(nr, nc);
  for r := 0 to nr - 1 do
    for c := 0 to nc - 1 do
      Result.data[r * nc + c] := M.data[(r + up) * M.cols + c + left];
end;

function MCrop(const M: Matrix; uprow: LongWord; leftcol: LongWord; downrow: LongWord; rightcol: LongWord): Matrix;
begin
  Result := CropRange(M, uprow, leftcol, downrow, rightcol);
end;

function MOneCol(const M: Matrix; col: LongWord): Matrix;
begin
  Result := CropRange(M, 0, col, Int64(M.rows) - 1, col);
end;

function MOneRow(const M: Matrix; row: LongWord): Matrix;
begin
  Result := CropRange(M, row, 0, row, Int64(M.cols) - 1);
end;

function MStamp(const M: Matrix; const S: Matrix; drow: LongWord; dcol: LongWord): Matrix;
var
  r, c: Integer;
begin
  if (Int64(drow) + S.rows > M.rows) or (Int64(dcol) + S.cols > M.cols) then
    // SimTwo's message, M's size first
    raise Exception.CreateFmt('Matrix(%d,%d) does not fit im matrix(%d,%d)!',
      [M.rows, M.cols, S.rows, S.cols]);
  NeedElements(S, 'MStamp');
  Result := M;
  SetLength(Result.data, Elements(Result));  // a copy of M's array, not M's own
  for r := 0 to S.rows - 1 do
    for c := 0 to S.cols - 1 do
      Result.data[(r + drow) * M.cols + c + dcol] := S.data[r * S.cols + c];
end;

function MStampCol(const M: Matrix; const S: Matrix; col: LongWord): Matrix;
begin
  Result := MStamp(M, S, 0, col);
end;

function MStampRow(const M: Matrix; const S: Matrix; row: LongWord): Matrix;
begin
  Result := MStamp(M, S, row, 0);
end;

{ --- files -------------------------------------------------------------------------------- }

// SimTwo's text format (Msave's): one line per row, each value as Pascal's Write prints a
// Double followed by a space, each line ended by CR LF. Loading counts the lines, then the
// values: Pascal's Read of a number at the whitespace before the end of the file reads one
// more (a 0), which SimTwo discounts, so a file whose last number ends the file comes out one
// value short (and is refused unless that still divides into the lines).
function Mload(const fname: string): Matrix;
var
  F: TextFile;
  lines, reads, cols, r, c: Integer;
  v: Double;
begin
  AssignFile(F, fname);
  Reset(F);
  try
    lines := 0;
    while not Eof(F) do
    begin
      ReadLn(F);
      Inc(lines);
    end;
    Reset(F);
    reads := 0;
    while not Eof(F) do
    begin
      Read(F, v);
      Inc(reads);
    end;
    Dec(reads);
    if (lines <= 0) or (reads <= 0) or (reads mod lines <> 0) then
      raise Exception.Create('Bad file format: cannot load matrix');
    cols := reads div lines;
    Result := Blank(lines, cols);
    Reset(F);
    for r := 0 to lines - 1 do
      for c := 0 to cols - 1 do
      begin
        Read(F, v);
        Result.data[r * cols + c] := v;
      end;
  finally
    CloseFile(F);
  end;
end;

procedure Msave(M: Matrix; const fname: string);
var
  F: TextFile;
  r, c: Integer;
  v: Double;
begin
  AssignFile(F, fname);
  Rewrite(F);
  try
    for r := 0 to Integer(M.rows) - 1 do
    begin
      for c := 0 to Integer(M.cols) - 1 do
      begin
        v := At(M, r, c);  // a Double variable: Write prints it with Double's default format
        Write(F, v);
        Write(F, ' ');
      end;
      Write(F, #13#10);
    end;
  finally
    CloseFile(F);
  end;
end;

{ --- interpolation ------------------------------------------------------------------------ }

function LinInterp(x0, x1, y0, y1, x: Double): Double;
begin
  Result := y0 + (x - x0) * (y1 - y0) / (x1 - x0);
end;

// SimTwo's (Utils.pas): the surface's rows span y (ymin..ymax), its columns x, but the node
// spacing for x is taken from the number of rows and for y from the number of columns, and
// the nodes are interpolated as if at ix * dx and iy * dy (dx = (rows - 1) / (xmax - xmin),
// dy = (cols - 1) / (ymax - ymin)): plain bilinear interpolation when xmin = ymin = 0 and
// dx = dy = 1. 0 for an empty surface or an empty range; x = xmax or y = ymax (or beyond)
// reads past the surface and raises Mgetv's error.
function BiLinInterp(Surf: Matrix; xmin: Double; xmax: Double; ymin: Double; ymax: Double; x: Double; y: Double): Double;
var
  dx, dy, a, b, c, d: Double;
  ix, iy: Int64;
begin
  Result := 0;
  if (Surf.rows = 0) or (Surf.cols = 0) then
    Exit;
  if (xmax - xmin = 0) or (ymax - ymin = 0) then
    Exit;
  dx := (Int64(Surf.rows) - 1) / (xmax - xmin);
  dy := (Int64(Surf.cols) - 1) / (ymax - ymin);
  ix := Floor((x - xmin) * dx);
  iy := Floor((y - ymin) * dy);
  a := At(Surf, iy, ix);
  b := At(Surf, iy, ix + 1);
  c := At(Surf, iy + 1, ix);
  d := At(Surf, iy + 1, ix + 1);
  Result := LinInterp(iy * dy, (iy + 1) * dy,
    LinInterp(ix * dx, (ix + 1) * dx, a, b, x),
    LinInterp(ix * dx, (ix + 1) * dx, c, d, x), y);
end;

{ --- the wire ----------------------------------------------------------------------------- }

function WireError(const s, why: string): Exception;
begin
  Result := Exception.CreateFmt('MatrixFromWire: %s in "%s"', [why, s]);
end;

function WireSettings: TFormatSettings;
begin
  Result := DefaultFormatSettings;
  Result.DecimalSeparator := '.';
  Result.ThousandSeparator := #0;
end;

{ A number as the link writes it: 17 significant digits read back as the same double;
  Free Pascal drops the sign of -0, so it is written back. Python reads "Nan" and "+Inf". }
function NumberToWire(v: Double): string;
begin
  Result := FloatToStrF(v, ffExponent, 17, 0, WireSettings);
  if PQWord(@v)^ = QWord(1) shl 63 then
    Result := '-' + Result;
end;

{ A number as Python's repr(float) writes it ([-]digits[.digits][e±digits], inf, nan).
  Free Pascal's StrToFloat may land one unit in the last place off (about 1 text in 25000):
  nothing a script can tell from the sim's own noise. }
function WireNumber(const t: string): Double;
var
  low: string;
begin
  low := LowerCase(t);
  if (low = 'inf') or (low = '+inf') then
    Exit(Infinity);
  if low = '-inf' then
    Exit(NegInfinity);
  if low = 'nan' then
    Exit(NaN);
  if not TryStrToFloat(t, Result, WireSettings) then
    raise EConvertError.CreateFmt('"%s" is not a number', [t]);
  if (t <> '') and (t[1] = '-') then  // by the sign bit: "-0.0" must stay -0
    PQWord(@Result)^ := PQWord(@Result)^ or (QWord(1) shl 63);
end;

function MatrixToWire(const M: Matrix): string;
var
  parts: array of string;
  i: Integer;
begin
  if Length(M.data) < Elements(M) then
    raise Exception.CreateFmt('MatrixToWire: a matrix (%d,%d) holding %d values',
      [M.rows, M.cols, Length(M.data)]);
  SetLength(parts, Elements(M) + 2);
  parts[0] := IntToStr(M.rows);
  parts[1] := IntToStr(M.cols);
  for i := 0 to Elements(M) - 1 do
    parts[i + 2] := NumberToWire(M.data[i]);
  Result := String.Join(';', parts);
end;

function MatrixFromWire(const s: string): Matrix;
var
  parts: TStringArray;
  rows, cols: Int64;
  i: Integer;
begin
  parts := s.Split([';']);
  if (Length(parts) < 2) or not TryStrToInt64(parts[0], rows) or
    not TryStrToInt64(parts[1], cols) or (rows < 0) or (cols < 0) or
    (rows > High(LongWord)) or (cols > High(LongWord)) then
    raise WireError(s, 'no "rows;cols;" sizes');
  if rows * cols <> Length(parts) - 2 then
    raise WireError(s, Format('%d values for a matrix (%d,%d)', [Length(parts) - 2, rows, cols]));
  Result := Blank(rows, cols);
  for i := 0 to High(Result.data) do
    try
      Result.data[i] := WireNumber(parts[i + 2]);
    except
      on E: EConvertError do
        raise WireError(s, E.Message);
    end;
end;

end.
