{ What SimTwo registers for its GUI, accepted by the headless host: PascalScript's Graphics
  types and colours, SimTwo's virtual-key codes, a canvas that draws nothing, the menu shortcut
  functions, and SimTwo's spray-gun and fire functions as no-ops.

  Only names a SimTwo script sees are in this interface. The lists are SimTwo's own:
  the colours and canvas members are those PascalScript's uPSC_graphics registers (with LCL's
  values), the VK_* codes are those ODERobotsPublished.pas registers (Windows virtual-key codes;
  SimTwo has no VK_0..VK_9 or VK_A..VK_Z: a script writes Ord('A')). Headless, nothing is shown:
  the canvas keeps its pen, brush and font settings and draws nothing, the spray gun paints
  nothing and measures zero, the fire does not burn. }
unit simtwogui;

{$mode delphi}{$H+}

interface

uses
  SysUtils, Classes, simtwoutils;

type
  TColor = LongInt;
  TFontStyle = (fsBold, fsItalic, fsUnderline, fsStrikeOut);
  TFontStyles = set of TFontStyle;
  TFontPitch = (fpDefault, fpVariable, fpFixed);
  TPenStyle = (psSolid, psDash, psDot, psDashDot, psDashDotDot, psClear, psInsideFrame);
  TPenMode = (pmBlack, pmWhite, pmNop, pmNot, pmCopy, pmNotCopy, pmMergePenNot, pmMaskPenNot,
    pmMergeNotPen, pmMaskNotPen, pmMerge, pmNotMerge, pmMask, pmNotMask, pmXor, pmNotXor);
  TBrushStyle = (bsSolid, bsClear, bsHorizontal, bsVertical, bsFDiagonal, bsBDiagonal, bsCross,
    bsDiagCross);

const
  // system colours: LCL's SYS_COLOR_BASE ($80000000) + the Windows colour index
  clScrollBar = TColor($80000000);
  clBackground = TColor($80000001);
  clActiveCaption = TColor($80000002);
  clInactiveCaption = TColor($80000003);
  clMenu = TColor($80000004);
  clWindow = TColor($80000005);
  clWindowFrame = TColor($80000006);
  clMenuText = TColor($80000007);
  clWindowText = TColor($80000008);
  clCaptionText = TColor($80000009);
  clActiveBorder = TColor($8000000A);
  clInactiveBorder = TColor($80000003);  // PascalScript registers clInactiveCaption's value
  clAppWorkSpace = TColor($8000000C);
  clHighlight = TColor($8000000D);
  clHighlightText = TColor($8000000E);
  clBtnFace = TColor($8000000F);
  clBtnShadow = TColor($80000010);
  clGrayText = TColor($80000011);
  clBtnText = TColor($80000012);
  clInactiveCaptionText = TColor($80000013);
  clBtnHighlight = TColor($80000014);
  cl3DDkShadow = TColor($80000015);
  cl3DLight = TColor($80000016);
  clInfoText = TColor($80000017);
  clInfoBk = TColor($80000018);
  // $BBGGRR
  clBlack = $000000;
  clMaroon = $000080;
  clGreen = $008000;
  clOlive = $008080;
  clNavy = $800000;
  clPurple = $800080;
  clTeal = $808000;
  clGray = $808080;
  clSilver = $C0C0C0;
  clRed = $0000FF;
  clLime = $00FF00;
  clYellow = $00FFFF;
  clBlue = $FF0000;
  clFuchsia = $FF00FF;
  clAqua = $FFFF00;
  clLtGray = $C0C0C0;
  clDkGray = $808080;
  clWhite = $FFFFFF;
  clNone = $1FFFFFFF;
  clDefault = $20000000;

  // SimTwo's virtual-key codes, for KeyPressed
  VK_LBUTTON = $01;
  VK_RBUTTON = $02;
  VK_CANCEL = $03;
  VK_MBUTTON = $04;
  VK_BACK = $08;
  VK_TAB = $09;
  VK_CLEAR = $0C;
  VK_RETURN = $0D;
  VK_SHIFT = $10;
  VK_CONTROL = $11;
  VK_MENU = $12;
  VK_PAUSE = $13;
  VK_CAPITAL = $14;
  VK_KANA = $15;
  VK_HANGUL = $15;
  VK_JUNJA = $17;
  VK_FINAL = $18;
  VK_HANJA = $19;
  VK_KANJI = $19;
  VK_CONVERT = $1C;
  VK_NONCONVERT = $1D;
  VK_ACCEPT = $1E;
  VK_MODECHANGE = $1F;
  VK_ESCAPE = $1B;
  VK_SPACE = $20;
  VK_PRIOR = $21;
  VK_NEXT = $22;
  VK_END = $23;
  VK_HOME = $24;
  VK_LEFT = $25;
  VK_UP = $26;
  VK_RIGHT = $27;
  VK_DOWN = $28;
  VK_SELECT = $29;
  VK_PRINT = $2A;
  VK_EXECUTE = $2B;
  VK_SNAPSHOT = $2C;
  VK_INSERT = $2D;
  VK_DELETE = $2E;
  VK_HELP = $2F;
  VK_LWIN = $5B;
  VK_RWIN = $5C;
  VK_APPS = $5D;
  VK_NUMPAD0 = $60;
  VK_NUMPAD1 = $61;
  VK_NUMPAD2 = $62;
  VK_NUMPAD3 = $63;
  VK_NUMPAD4 = $64;
  VK_NUMPAD5 = $65;
  VK_NUMPAD6 = $66;
  VK_NUMPAD7 = $67;
  VK_NUMPAD8 = $68;
  VK_NUMPAD9 = $69;
  VK_MULTIPLY = $6A;
  VK_ADD = $6B;
  VK_SEPARATOR = $6C;
  VK_SUBTRACT = $6D;
  VK_DECIMAL = $6E;
  VK_DIVIDE = $6F;
  VK_F1 = $70;
  VK_F2 = $71;
  VK_F3 = $72;
  VK_F4 = $73;
  VK_F5 = $74;
  VK_F6 = $75;
  VK_F7 = $76;
  VK_F8 = $77;
  VK_F9 = $78;
  VK_F10 = $79;
  VK_F11 = $7A;
  VK_F12 = $7B;
  VK_F13 = $7C;
  VK_F14 = $7D;
  VK_F15 = $7E;
  VK_F16 = $7F;
  VK_F17 = $80;
  VK_F18 = $81;
  VK_F19 = $82;
  VK_F20 = $83;
  VK_F21 = $84;
  VK_F22 = $85;
  VK_F23 = $86;
  VK_F24 = $87;
  VK_NUMLOCK = $90;
  VK_SCROLL = $91;
  VK_LSHIFT = $A0;
  VK_RSHIFT = $A1;
  VK_LCONTROL = $A2;
  VK_RCONTROL = $A3;
  VK_LMENU = $A4;
  VK_RMENU = $A5;
  VK_PROCESSKEY = $E5;
  VK_ATTN = $F6;
  VK_CRSEL = $F7;
  VK_EXSEL = $F8;
  VK_EREOF = $F9;
  VK_PLAY = $FA;
  VK_ZOOM = $FB;
  VK_NONAME = $FC;
  VK_PA1 = $FD;
  VK_OEM_CLEAR = $FE;

type
  { The graphics objects' common ancestor; OnChange is never called headless. }
  TGraphicsObject = class(TPersistent)
  private
    FOnChange: TNotifyEvent;
  public
    property OnChange: TNotifyEvent read FOnChange write FOnChange;
  end;

  { A font's settings, kept and never used. }
  TFont = class(TGraphicsObject)
  private
    FHandle, FHeight, FSize, FPixelsPerInch: LongInt;
    FColor: TColor;
    FName: string;
    FPitch: Byte;
    FStyle: TFontStyles;
  public
    constructor Create;
    property Handle: LongInt read FHandle write FHandle;
    property Color: TColor read FColor write FColor;
    property Height: LongInt read FHeight write FHeight;
    property Name: string read FName write FName;
    property Pitch: Byte read FPitch write FPitch;
    property Size: LongInt read FSize write FSize;
    property PixelsPerInch: LongInt read FPixelsPerInch write FPixelsPerInch;
    property Style: TFontStyles read FStyle write FStyle;
  end;

  { A pen's settings (black, 1 pixel, solid, copy), kept and never used. }
  TPen = class(TGraphicsObject)
  private
    FColor: TColor;
    FMode: TPenMode;
    FStyle: TPenStyle;
    FWidth: LongInt;
  public
    constructor Create;
    property Color: TColor read FColor write FColor;
    property Mode: TPenMode read FMode write FMode;
    property Style: TPenStyle read FStyle write FStyle;
    property Width: LongInt read FWidth write FWidth;
  end;

  { A brush's settings (white, solid), kept and never used. }
  TBrush = class(TGraphicsObject)
  private
    FColor: TColor;
    FStyle: TBrushStyle;
  public
    constructor Create;
    property Color: TColor read FColor write FColor;
    property Style: TBrushStyle read FStyle write FStyle;
  end;

  { A canvas with PascalScript's members that draws nothing: every drawing call does nothing,
    Pixels[] reads 0 (clBlack) and ignores writes, TextWidth and TextHeight are 0. }
  TCanvas = class(TPersistent)
  private
    FBrush: TBrush;
    FFont: TFont;
    FPen: TPen;
    FHandle: LongInt;
    FCopyMode: Byte;
    function GetPixel(X, Y: LongInt): TColor;
    procedure SetPixel(X, Y: LongInt; Value: TColor);
  public
    constructor Create;
    destructor Destroy; override;
    procedure Arc(X1, Y1, X2, Y2, X3, Y3, X4, Y4: LongInt);
    procedure Chord(X1, Y1, X2, Y2, X3, Y3, X4, Y4: LongInt);
    procedure Ellipse(X1, Y1, X2, Y2: LongInt);
    procedure FillRect(const Rect: TRect);
    procedure FloodFill(X, Y: LongInt; Color: TColor; FillStyle: Byte);
    procedure LineTo(X, Y: LongInt);
    procedure MoveTo(X, Y: LongInt);
    procedure Pie(X1, Y1, X2, Y2, X3, Y3, X4, Y4: LongInt);
    procedure Rectangle(X1, Y1, X2, Y2: LongInt);
    procedure Refresh;
    procedure RoundRect(X1, Y1, X2, Y2, X3, Y3: LongInt);
    function TextHeight(Text: string): LongInt;
    procedure TextOut(X, Y: LongInt; Text: string);
    function TextWidth(Text: string): LongInt;
    property Handle: LongInt read FHandle write FHandle;
    property Pixels[X, Y: LongInt]: TColor read GetPixel write SetPixel;
    property Brush: TBrush read FBrush;
    property CopyMode: Byte read FCopyMode write FCopyMode;
    property Font: TFont read FFont;
    property Pen: TPen read FPen;
  end;

  { The spray gun's types (SimTwo's ODERobotsPublished.pas): a paint target's bounding box
    (m, world), its triangles, and how the target is shown. }
  TExtents = record
    Min: TPoint3D;
    Max: TPoint3D;
  end;

  TFace = record
    vertice0: TPoint3D;
    vertice1: TPoint3D;
    vertice2: TPoint3D;
    center: TPoint3D;
    normal: TPoint3D;
    area: Double;
    neighbors: array of LongInt;
  end;

  TTriangles = array of TFace;

  { Bin counts. SimTwo's published sources do not show its definition; LongInt elements let
    a script read them into Integer and Double variables alike. }
  THistogram = array of LongInt;

  TPaintVisuals = (pmPaint, pmHeatmap, pmResult);

{ Solids' and obstacles' canvases: headless, one shared canvas that draws nothing, for any
  index; SolidCanvasClear does nothing. }
function GetSolidCanvas(R: LongInt; i: LongInt): TCanvas;
function GetObstacleCanvas(i: LongInt): TCanvas;
procedure SolidCanvasClear(R: LongInt; i: LongInt);

{ The spray gun, headless: nothing is painted. The gun's distance, the target's extents and
  every thickness and coverage measure are 0, the histogram and the triangle list empty; the
  setters do nothing. }
function GetPaintGunMinDist(i: LongInt): Double;
function GetPaintTargetExtents(i: LongInt): TExtents;
procedure ResetPaintTargetPaint(i: LongInt);
procedure SetPaintTargetPaintMode(i: LongInt; paintMode: TPaintVisuals);
procedure SetSprayGunOn(i: LongInt);
procedure SetSprayGunOff(i: LongInt);
function CalculateSprayThicknessHistogram(i: LongInt; numberOfBins: LongInt): THistogram;
function CalculateAvgSprayThickness(i: LongInt): Double;
function CalculateSDSprayThickness(i: LongInt): Double;
function CalculatePosAvgSprayThickness(i: LongInt): Double;
function CalculatePosSDSprayThickness(i: LongInt): Double;
function CalculatePosMinSprayThickness(i: LongInt): Double;
function CalculateMinSprayThickness(i: LongInt): Double;
function CalculateMaxSprayThickness(i: LongInt): Double;
function CalculateSprayCoverage(i: LongInt): Double;
function GetPaintTargetTriangles(i: LongInt): TTriangles;
procedure SetResultTrianglesColor(i: LongInt; const colors: array of TPoint3D);

{ The fire effect, headless: does nothing (scale and position in m, world). }
procedure SetFireScale(x: Double; y: Double; z: Double);
procedure SetFirePosition(x: Double; y: Double; z: Double);
procedure StartFire;
procedure StopFire;
procedure StopSolidFire(R: LongInt; I: LongInt);
procedure StartSolidFire(R: LongInt; I: LongInt);

{ A menu shortcut (key code + $2000 Shift + $4000 Ctrl + $8000 Alt) as 'Shift+Ctrl+Alt+Key'
  with the VCL's key names (A..Z, 0..9, F1..F12, BkSp, Tab, Enter, Esc, Space, PgUp, PgDn,
  End, Home, Left, Up, Right, Down, Ins, Del); '' for a key without one of those names. }
function ShortCutToText(ShortCut: Word): string;
{ The inverse, case-insensitive; 0 for text it cannot read. }
function TextToShortCut(Text: string): Word;

implementation

const
  scShift = $2000;
  scCtrl = $4000;
  scAlt = $8000;

var
  shared: TCanvas;

constructor TFont.Create;
begin
  inherited Create;
  FName := 'default';
  FColor := clDefault;
  FPixelsPerInch := 96;
end;

constructor TPen.Create;
begin
  inherited Create;
  FColor := clBlack;
  FMode := pmCopy;
  FWidth := 1;
end;

constructor TBrush.Create;
begin
  inherited Create;
  FColor := clWhite;
end;

constructor TCanvas.Create;
begin
  inherited Create;
  FBrush := TBrush.Create;
  FFont := TFont.Create;
  FPen := TPen.Create;
end;

destructor TCanvas.Destroy;
begin
  FBrush.Free;
  FFont.Free;
  FPen.Free;
  inherited Destroy;
end;

function TCanvas.GetPixel(X, Y: LongInt): TColor; begin Result := 0; end;
procedure TCanvas.SetPixel(X, Y: LongInt; Value: TColor); begin end;
procedure TCanvas.Arc(X1, Y1, X2, Y2, X3, Y3, X4, Y4: LongInt); begin end;
procedure TCanvas.Chord(X1, Y1, X2, Y2, X3, Y3, X4, Y4: LongInt); begin end;
procedure TCanvas.Ellipse(X1, Y1, X2, Y2: LongInt); begin end;
procedure TCanvas.FillRect(const Rect: TRect); begin end;
procedure TCanvas.FloodFill(X, Y: LongInt; Color: TColor; FillStyle: Byte); begin end;
procedure TCanvas.LineTo(X, Y: LongInt); begin end;
procedure TCanvas.MoveTo(X, Y: LongInt); begin end;
procedure TCanvas.Pie(X1, Y1, X2, Y2, X3, Y3, X4, Y4: LongInt); begin end;
procedure TCanvas.Rectangle(X1, Y1, X2, Y2: LongInt); begin end;
procedure TCanvas.Refresh; begin end;
procedure TCanvas.RoundRect(X1, Y1, X2, Y2, X3, Y3: LongInt); begin end;
function TCanvas.TextHeight(Text: string): LongInt; begin Result := 0; end;
procedure TCanvas.TextOut(X, Y: LongInt; Text: string); begin end;
function TCanvas.TextWidth(Text: string): LongInt; begin Result := 0; end;

function GetSolidCanvas(R: LongInt; i: LongInt): TCanvas; begin Result := shared; end;
function GetObstacleCanvas(i: LongInt): TCanvas; begin Result := shared; end;
procedure SolidCanvasClear(R: LongInt; i: LongInt); begin end;

function GetPaintGunMinDist(i: LongInt): Double; begin Result := 0; end;
function GetPaintTargetExtents(i: LongInt): TExtents;
begin FillChar(Result, SizeOf(Result), 0); end;
procedure ResetPaintTargetPaint(i: LongInt); begin end;
procedure SetPaintTargetPaintMode(i: LongInt; paintMode: TPaintVisuals); begin end;
procedure SetSprayGunOn(i: LongInt); begin end;
procedure SetSprayGunOff(i: LongInt); begin end;
function CalculateSprayThicknessHistogram(i: LongInt; numberOfBins: LongInt): THistogram;
begin Result := nil; end;
function CalculateAvgSprayThickness(i: LongInt): Double; begin Result := 0; end;
function CalculateSDSprayThickness(i: LongInt): Double; begin Result := 0; end;
function CalculatePosAvgSprayThickness(i: LongInt): Double; begin Result := 0; end;
function CalculatePosSDSprayThickness(i: LongInt): Double; begin Result := 0; end;
function CalculatePosMinSprayThickness(i: LongInt): Double; begin Result := 0; end;
function CalculateMinSprayThickness(i: LongInt): Double; begin Result := 0; end;
function CalculateMaxSprayThickness(i: LongInt): Double; begin Result := 0; end;
function CalculateSprayCoverage(i: LongInt): Double; begin Result := 0; end;
function GetPaintTargetTriangles(i: LongInt): TTriangles; begin Result := nil; end;
procedure SetResultTrianglesColor(i: LongInt; const colors: array of TPoint3D); begin end;

procedure SetFireScale(x: Double; y: Double; z: Double); begin end;
procedure SetFirePosition(x: Double; y: Double; z: Double); begin end;
procedure StartFire; begin end;
procedure StopFire; begin end;
procedure StopSolidFire(R: LongInt; I: LongInt); begin end;
procedure StartSolidFire(R: LongInt; I: LongInt); begin end;

{ --- menu shortcuts ---------------------------------------------------------------------------- }

{ The VCL's name of a key code ('' if it has none here). }
function KeyName(key: Word): string;
begin
  case key of
    $08: Result := 'BkSp';
    $09: Result := 'Tab';
    $0D: Result := 'Enter';
    $1B: Result := 'Esc';
    $20: Result := 'Space';
    $21: Result := 'PgUp';
    $22: Result := 'PgDn';
    $23: Result := 'End';
    $24: Result := 'Home';
    $25: Result := 'Left';
    $26: Result := 'Up';
    $27: Result := 'Right';
    $28: Result := 'Down';
    $2D: Result := 'Ins';
    $2E: Result := 'Del';
    $30..$39, $41..$5A: Result := Chr(key);
    $70..$7B: Result := 'F' + IntToStr(key - $6F);
  else
    Result := '';
  end;
end;

function ShortCutToText(ShortCut: Word): string;
var
  name: string;
begin
  name := KeyName(ShortCut and $FF);
  if name = '' then
    Exit('');
  Result := '';
  if ShortCut and scShift <> 0 then
    Result := Result + 'Shift+';
  if ShortCut and scCtrl <> 0 then
    Result := Result + 'Ctrl+';
  if ShortCut and scAlt <> 0 then
    Result := Result + 'Alt+';
  Result := Result + name;
end;

function TextToShortCut(Text: string): Word;
const
  Modifiers: array[0..2] of string = ('SHIFT+', 'CTRL+', 'ALT+');
  Bits: array[0..2] of Word = (scShift, scCtrl, scAlt);
var
  rest: string;
  shift: Word;
  key, m: LongInt;
  found: Boolean;
begin
  rest := UpperCase(Trim(Text));
  shift := 0;
  repeat
    found := False;
    for m := 0 to High(Modifiers) do
      if Copy(rest, 1, Length(Modifiers[m])) = Modifiers[m] then
      begin
        shift := shift or Bits[m];
        Delete(rest, 1, Length(Modifiers[m]));
        found := True;
      end;
  until not found;
  for key := 1 to $FF do
    if (rest <> '') and (UpperCase(KeyName(key)) = rest) then
      Exit(key or shift);
  Result := 0;
end;

initialization
  shared := TCanvas.Create;

finalization
  shared.Free;

end.
