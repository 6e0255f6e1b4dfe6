{ SimTwo's binary packet helpers for the headless host (SimTwo's rlan.pas, simtwo-spec.md
  §4.3): a TUDPBuffer is filled with little-endian values, no padding, then sent with
  WriteUDPData(ip, port, NetStringBuffer(buf)); reads consume it from ReadDisp.

  Only names a SimTwo script sees are in this interface. The layout is SimTwo's, byte for byte:
  a write of n bytes raises 'Write: UDP Message size too big' when MessSize + n >= 1500 (so a
  packet holds at most 1499 bytes), a read past MessSize raises 'Read: UDP Message size too
  big', and ClearUDPBuffer does not reset ReadDisp. }
unit simtwonet;

{$mode delphi}{$H+}

interface

uses
  SysUtils;

type
  TUDPBuffer = record
    data: array[0..1499] of Byte;
    MessSize, ReadDisp: LongInt;
  end;

{ All 1500 data bytes zeroed and MessSize := 0; ReadDisp is left as it was. }
procedure ClearUDPBuffer(var Buf: TUDPBuffer);
{ ReadDisp := disp; -1 or anything past MessSize means MessSize (the end). }
procedure NetBufferSeek(var Buf: TUDPBuffer; disp: LongInt);
{ The first MessSize bytes, one character each, to pass to WriteUDPData. }
function NetStringBuffer(var Buf: TUDPBuffer): string;

{ Appends at MessSize: a byte, a uint16, an int16, an int32, an IEEE-754 float32. }
procedure NetPutByte(var Buf: TUDPBuffer; value: Byte);
procedure NetPutWord(var Buf: TUDPBuffer; value: Word);
procedure NetPutShort(var Buf: TUDPBuffer; value: SmallInt);
procedure NetPutInt(var Buf: TUDPBuffer; value: LongInt);
procedure NetPutFloat(var Buf: TUDPBuffer; value: Single);
{ A uint16 length, then the string's bytes (no terminator). }
procedure NetPutString(var Buf: TUDPBuffer; str: string);
{ An angle (rad) as the uint16 round((NormalizeAngle(value) + pi) * 10000): 0.1 mrad steps. }
procedure NetPutAngle(var Buf: TUDPBuffer; value: Double);

{ The byte at ReadDisp without consuming it; 0 when ReadDisp is past MessSize (the byte at
  ReadDisp = MessSize is whatever the buffer holds there). }
function NetPeekByte(var Buf: TUDPBuffer): Byte;
{ Consume from ReadDisp what the matching NetPut* wrote. }
function NetGetByte(var Buf: TUDPBuffer): Byte;
function NetGetWord(var Buf: TUDPBuffer): Word;
function NetGetShort(var Buf: TUDPBuffer): SmallInt;
function NetGetInt(var Buf: TUDPBuffer): LongInt;
function NetGetFloat(var Buf: TUDPBuffer): Single;
function NetGetString(var Buf: TUDPBuffer): string;
{ The angle NetPutAngle wrote: NormalizeAngle(w / 10000 - pi), rad. }
function NetGetAngle(var Buf: TUDPBuffer): Double;

{ rlan.pas's test hook: does nothing. }
procedure Test(var B: Double);

implementation

uses
  simtwoutils;

const
  BufSize = 1500;
  PiD: Double = Pi;  // in Double, as SimTwo's 64-bit build computes

{ Appends n bytes (already little-endian) at MessSize. }
procedure PutBytes(var Buf: TUDPBuffer; const bytes; n: LongInt);
begin
  if Buf.MessSize + n >= BufSize then
    raise Exception.Create('Write: UDP Message size too big');
  if n > 0 then
    Move(bytes, Buf.data[Buf.MessSize], n);
  Buf.MessSize := Buf.MessSize + n;
end;

{ Consumes n bytes at ReadDisp. }
procedure GetBytes(var Buf: TUDPBuffer; var bytes; n: LongInt);
begin
  if Buf.ReadDisp + n > Buf.MessSize then
    raise Exception.Create('Read: UDP Message size too big');
  if n > 0 then
    Move(Buf.data[Buf.ReadDisp], bytes, n);
  Buf.ReadDisp := Buf.ReadDisp + n;
end;

procedure ClearUDPBuffer(var Buf: TUDPBuffer);
begin
  FillChar(Buf.data, SizeOf(Buf.data), 0);
  Buf.MessSize := 0;
end;

procedure NetBufferSeek(var Buf: TUDPBuffer; disp: LongInt);
begin
  if (disp > Buf.MessSize) or (disp = -1) then
    disp := Buf.MessSize;
  Buf.ReadDisp := disp;
end;

function NetStringBuffer(var Buf: TUDPBuffer): string;
begin
  SetLength(Result, Buf.MessSize);
  if Buf.MessSize > 0 then
    Move(Buf.data[0], Result[1], Buf.MessSize);
end;

// SimTwo copies the values' memory on x86 (little-endian); NtoLE/LEtoN keep that byte order
// on any CPU.

procedure NetPutByte(var Buf: TUDPBuffer; value: Byte);
begin
  PutBytes(Buf, value, 1);
end;

procedure NetPutWord(var Buf: TUDPBuffer; value: Word);
begin
  value := NtoLE(value);
  PutBytes(Buf, value, 2);
end;

procedure NetPutShort(var Buf: TUDPBuffer; value: SmallInt);
begin
  value := NtoLE(value);
  PutBytes(Buf, value, 2);
end;

procedure NetPutInt(var Buf: TUDPBuffer; value: LongInt);
begin
  value := NtoLE(value);
  PutBytes(Buf, value, 4);
end;

procedure NetPutFloat(var Buf: TUDPBuffer; value: Single);
var
  bits: LongWord;
begin
  Move(value, bits, 4);
  bits := NtoLE(bits);
  PutBytes(Buf, bits, 4);
end;

procedure NetPutString(var Buf: TUDPBuffer; str: string);
var
  len: Word;
begin
  // SimTwo writes the length first, so a string too long for the packet still adds it
  len := Word(Length(str));
  NetPutWord(Buf, len);
  if len > 0 then
    PutBytes(Buf, str[1], len);
end;

procedure NetPutAngle(var Buf: TUDPBuffer; value: Double);
var
  steps: Double;
begin
  steps := (NormalizeAngle(value) + PiD) * 10000;
  NetPutWord(Buf, Round(steps));
end;

function NetPeekByte(var Buf: TUDPBuffer): Byte;
begin
  Result := 0;
  if Buf.ReadDisp > Buf.MessSize then
    Exit;
  Result := Buf.data[Buf.ReadDisp];
end;

function NetGetByte(var Buf: TUDPBuffer): Byte;
begin
  GetBytes(Buf, Result, 1);
end;

function NetGetWord(var Buf: TUDPBuffer): Word;
begin
  GetBytes(Buf, Result, 2);
  Result := LEtoN(Result);
end;

function NetGetShort(var Buf: TUDPBuffer): SmallInt;
begin
  GetBytes(Buf, Result, 2);
  Result := LEtoN(Result);
end;

function NetGetInt(var Buf: TUDPBuffer): LongInt;
begin
  GetBytes(Buf, Result, 4);
  Result := LEtoN(Result);
end;

function NetGetFloat(var Buf: TUDPBuffer): Single;
var
  bits: LongWord;
begin
  GetBytes(Buf, bits, 4);
  bits := LEtoN(bits);
  Move(bits, Result, 4);
end;

function NetGetString(var Buf: TUDPBuffer): string;
var
  size: Word;
begin
  Result := '';
  size := NetGetWord(Buf);
  if size = 0 then
    Exit;
  SetLength(Result, size);
  GetBytes(Buf, Result[1], size);
end;

function NetGetAngle(var Buf: TUDPBuffer): Double;
begin
  Result := NormalizeAngle(NetGetWord(Buf) / 10000 - PiD);
end;

procedure Test(var B: Double);
begin
end;

end.
