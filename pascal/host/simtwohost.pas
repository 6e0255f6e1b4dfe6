{ SimTwo's script functions for the headless host, with SimTwo's names, signatures and meanings
  (simtwo-spec.md §4), over the lock-step link to the Python sim (docs/pascal.md).

  Before each Control call the sim sends "step"; the host takes the datagrams that arrived,
  runs the script, and answers with the script's WriteLn lines, the datagrams it sent and read,
  and "done". The functions on the sim's bodies, axes, sensors, sheet, trails and devices are
  calls to the sim during the Control call: "call NAME ARG..." out, "ret VALUE..." or
  "err MESSAGE" back (numbers in decimal, strings, matrices and records hex-encoded), so each
  has the Python sim's semantics (sim/api/) and sees what the calls before it did. The script
  socket, the scene constants, the clock and the random generator are the host's own. }
unit simtwohost;

{$mode delphi}{$H+}

interface

uses
  // TPoint3D is simtwoutils': one type for every unit
  SysUtils, Classes, Math, BaseUnix, Sockets, simtwomatrix, simtwoutils;

type
  TState2D = record
    x, y, angle: Double;
  end;

  TAxisState = record
    pos, vel, Torque, Vm, Im: Double;
  end;

  TRGBAColor = record
    Red, Green, Blue, alpha: LongInt;
  end;

  TMotorPars = record
    Ri, Li, Ki, Vmax, Imax, GearRatio: Double;
    simple, active: Boolean;
  end;

  TMotorControllerPars = record
    Ki, Kd, Kp, Kf: Double;
  end;

  TFrictionDef = record
    Bv, Fc, CoulombLimit: Double;
  end;

  TAxisPoint = record
    pos, speed, final_time: Double;
  end;

  TScriptProc = procedure;

var
  // SimTwo's script variable: completed Control calls × the physics step (spec §4.5).
  Time: Double;

{ The sim's: robots, solids, shells, things, obstacles, sensors, axes, trails, keyboard,
  path planning, charts, serial port, sheet, Modbus, camera (sim/api/). }
procedure SetRobotPos(R: LongInt; x: Double; y: Double; z: Double; teta: Double);
function GetRobotIndex(ID: string): LongInt;
function GetRobotPos2D(R: LongInt): TState2D;
function GetRobotVel2D(R: LongInt): TState2D;
function GetRobotCenterOfMass(R: LongInt): TPoint3D;
function GetSolidIndex(R: LongInt; ID: string): LongInt;
procedure SetSolidMass(R: LongInt; i: LongInt; nmass: Double);
function GetSolidMass(R: LongInt; i: LongInt): Double;
function GetSolidCenterOfMass(R: LongInt; i: LongInt): TPoint3D;
procedure SetSolidPos(R: LongInt; i: LongInt; x: Double; y: Double; z: Double);
procedure SetSolidPosMat(R: LongInt; i: LongInt; const P: Matrix);
procedure SetSolidRotationMat(R: LongInt; i: LongInt; const Rot: Matrix);
procedure SetSolidLinearVel(R: LongInt; i: LongInt; x: Double; y: Double; z: Double);
procedure SetSolidAngularVel(R: LongInt; i: LongInt; x: Double; y: Double; z: Double);
function GetSolidPos(R: LongInt; i: LongInt): TPoint3D;
function GetSolidLinearVel(R: LongInt; i: LongInt): TPoint3D;
function GetSolidPosMat(R: LongInt; i: LongInt): Matrix;
function GetSolidLinearVelMat(R: LongInt; i: LongInt): Matrix;
function GetSolidRotMat(R: LongInt; i: LongInt): Matrix;
function GetSolidAgularVelMat(R: LongInt; i: LongInt): Matrix;
function GetSolidTag(R: LongInt; i: LongInt): string;
procedure SetSolidTag(R: LongInt; i: LongInt; newTag: string);
function GetShellTag(R: LongInt; i: LongInt): string;
procedure SetShellTag(R: LongInt; i: LongInt; newTag: string);
function GetRobotX(R: LongInt): Double;
function GetRobotY(R: LongInt): Double;
function GetRobotTheta(R: LongInt): Double;
function GetRobotVx(R: LongInt): Double;
function GetRobotVy(R: LongInt): Double;
function GetRobotW(R: LongInt): Double;
function GetSolidX(R: LongInt; i: LongInt): Double;
function GetSolidY(R: LongInt; i: LongInt): Double;
function GetSolidZ(R: LongInt; i: LongInt): Double;
function GetSolidTheta(R: LongInt; i: LongInt): Double;
function GetSolidVx(R: LongInt; i: LongInt): Double;
function GetSolidVy(R: LongInt; i: LongInt): Double;
function GetSolidVz(R: LongInt; i: LongInt): Double;
function GetSolidColor(R: LongInt; i: LongInt): TRGBAColor;
procedure SetSolidColor(R: LongInt; I: LongInt; Red: Byte; Green: Byte; Blue: Byte);
procedure SetSolidSurfaceFriction(R: LongInt; i: LongInt; mu: Double; mu2: Double);
procedure SetSolidForce(R: LongInt; i: LongInt; Fx: Double; Fy: Double; Fz: Double);
function GetSolidSize(R: LongInt; i: LongInt): TPoint3D;
procedure SetSolidSize(R: LongInt; i: LongInt; x: Double; y: Double; z: Double);
function GetGlobalSensorIndex(ID: string): LongInt;
function GetGlobalSensorVal(i: LongInt): Double;
function GetGlobalSensorValues(i: LongInt): Matrix;
procedure SetGlobalSensorVin(i: LongInt; Vin: Byte);
procedure SetSensorVin(R: LongInt; i: LongInt; Vin: Byte);
function GetSensorIndex(R: LongInt; ID: string): LongInt;
function GetSensorVal(R: LongInt; i: LongInt): Double;
procedure SetSensorColor(R: LongInt; i: LongInt; Red: Byte; Green: Byte; Blue: Byte);
function GetSensorValues(R: LongInt; i: LongInt): Matrix;
function GetThingIndex(ID: string): LongInt;
function GetThingsCount(): LongInt;
function GetThingColor(T: LongInt; c: LongInt): TRGBAColor;
procedure SetThingColor(T: LongInt; c: LongInt; Red: Byte; Green: Byte; Blue: Byte);
function GetThingPos(T: LongInt): TPoint3D;
procedure SetThingPos(T: LongInt; x: Double; y: Double; z: Double);
function GetThingRotMat(T: LongInt): Matrix;
procedure SetThingRotationMat(T: LongInt; const Rot: Matrix);
function GetThingAgularVelMat(T: LongInt): Matrix;
function GetThingSize(T: LongInt): TPoint3D;
procedure SetThingSize(T: LongInt; x: Double; y: Double; z: Double);
function AddThingBox(ID: string; mass: Double; posx: Double; posY: Double; posZ: Double; sizeX: Double; sizeY: Double; sizeZ: Double; rgb24: LongInt): LongInt;
function AddThingSphere(ID: string; mass: Double; posX: Double; posY: Double; posZ: Double; radius: Double; rgb24: LongInt): LongInt;
function AddThingCylinder(ID: string; mass: Double; posx: Double; posY: Double; posZ: Double; radius: Double; len: Double; rgb24: LongInt): LongInt;
function DeleteThing(ID: string): LongInt;
procedure MeshThing(ID: string; MeshFile: string; MeshShadowFile: string; MeshScale: Double; MeshCastsShadows: Boolean);
procedure SetThingForce(T: LongInt; Fx: Double; Fy: Double; Fz: Double);
procedure SetThingForceAtRelPos(T: LongInt; Fx: Double; Fy: Double; Fz: Double; Px: Double; Py: Double; Pz: Double);
procedure SetThingRelForce(T: LongInt; Fx: Double; Fy: Double; Fz: Double);
procedure SetThingRelForceAtRelPos(T: LongInt; Fx: Double; Fy: Double; Fz: Double; Px: Double; Py: Double; Pz: Double);
procedure SetThingSurfaceMu(T: LongInt; mu: Double; mu2: Double);
function GetThingSpeed(T: LongInt): TPoint3D;
procedure SetThingSpeed(T: LongInt; vx: Double; vy: Double; vz: Double);
procedure SetThingLinearVel(T: LongInt; x: Double; y: Double; z: Double);
procedure SetThingAngularVel(T: LongInt; x: Double; y: Double; z: Double);
function GetThingAngularVel(T: LongInt): TPoint3D;
procedure ClearThings();
function GetShellPos(R: LongInt; i: LongInt): TPoint3D;
procedure SetShellColor(R: LongInt; i: LongInt; Red: Byte; Green: Byte; Blue: Byte);
function GetShellColor(R: LongInt; i: LongInt): TRGBAColor;
function GetObstacleIndex(ID: string): LongInt;
procedure SetObstacleColor(I: LongInt; Red: Byte; Green: Byte; Blue: Byte);
function GetObstacleColor(I: LongInt): TRGBAColor;
function GetObstaclePos(T: LongInt): TPoint3D;
procedure SetObstaclePos(T: LongInt; x: Double; y: Double; z: Double);
function GetObstacleRotMat(T: LongInt): Matrix;
procedure SetObstacleRotationMat(T: LongInt; const Rot: Matrix);
function AddOBstacleBox(ID: string; posx: Double; posY: Double; posZ: Double; sizeX: Double; sizeY: Double; sizeZ: Double; rgb24: LongInt): LongInt;
function DeleteObstacle(ID: string): LongInt;
procedure ClearObstacles();
function GetAxisOdo(R: LongInt; i: LongInt): LongInt;
function GetAxisState(R: LongInt; i: LongInt): TAxisState;
function GetAxisPos(R: LongInt; i: LongInt): Double;
function GetAxisSpeed(R: LongInt; i: LongInt): Double;
function GetAxisTorque(R: LongInt; i: LongInt): Double;
function GetAxisI(R: LongInt; i: LongInt): Double;
function GetAxisU(R: LongInt; i: LongInt): Double;
function GetAxisUIPower(R: LongInt; i: LongInt): Double;
function GetAxisTWPower(R: LongInt; i: LongInt): Double;
function GetAxisStateRef(R: LongInt; i: LongInt): TAxisState;
function GetAxisPosRef(R: LongInt; i: LongInt): Double;
function GetAxisSpeedRef(R: LongInt; i: LongInt): Double;
function GetAxisMotorSpeed(R: LongInt; i: LongInt): Double;
function GetAxisMotorPos(R: LongInt; i: LongInt): Double;
function GetAxisMotorPosDeg(R: LongInt; i: LongInt): Double;
function GetAxisEnergy(R: LongInt; i: LongInt): Double;
procedure ResetAxisEnergy(R: LongInt; i: LongInt);
procedure SetMotorPars(R: LongInt; i: LongInt; const aMotorPars: TMotorPars);
function GetMotorPars(R: LongInt; i: LongInt): TMotorPars;
procedure SetMotorControllerPars(R: LongInt; i: LongInt; nKi: Double; nKd: Double; nKp: Double; nKf: Double);
function GetMotorControllerPars(R: LongInt; i: LongInt): TMotorControllerPars;
procedure SetMotorControllerMode(R: LongInt; i: LongInt; newMode: string);
function GetMotorControllerMode(R: LongInt; i: LongInt): string;
procedure SetMotorControllerState(R: LongInt; i: LongInt; newState: Boolean);
function GetMotorControllerState(R: LongInt; i: LongInt): Boolean;
procedure SetMotorActive(R: LongInt; i: LongInt; nState: Boolean);
function IsMotorActive(R: LongInt; i: LongInt): Boolean;
procedure SetFrictionDef(R: LongInt; i: LongInt; nBv: Double; nFc: Double; nCoulombLimit: Double);
function GetFrictionDef(R: LongInt; i: LongInt): TFrictionDef;
procedure SetBeltSpeed(R: LongInt; i: LongInt; nSpeed: Double);
function GetBeltSpeed(R: LongInt; i: LongInt): Double;
procedure SetAxisSpring(R: LongInt; i: LongInt; k: Double; ZeroPos: Double);
procedure SetAxisStateRef(R: LongInt; i: LongInt; const aState: TAxisState);
procedure SetAxisPosRef(R: LongInt; i: LongInt; aPos: Double);
procedure SetAxisSpeedRef(R: LongInt; i: LongInt; aSpeed: Double);
procedure SetAxisVoltageRef(R: LongInt; i: LongInt; aVoltage: Double);
procedure SetAxisTorqueRef(R: LongInt; i: LongInt; aTorque: Double);
function GetAxisPosDeg(R: LongInt; i: LongInt): Double;
function GetAxisSpeedDeg(R: LongInt; i: LongInt): Double;
function GetAxisPosRefDeg(R: LongInt; i: LongInt): Double;
function GetAxisSpeedRefDeg(R: LongInt; i: LongInt): Double;
function GetAxisIndex(R: LongInt; ID: string; i: LongInt): LongInt;
procedure LoadJointWayPoints(r: LongInt; JointPointsFileName: string);
procedure SaveJointWayPoints(r: LongInt; JointPointsFileName: string);
function CountJointWayPoints(R: LongInt; i: LongInt): LongInt;
function GetJointWayPoint(R: LongInt; i: LongInt; idx: LongInt): TAxisPoint;
procedure SetJointWayPoint(R: LongInt; i: LongInt; idx: LongInt; apos: Double; aspeed: Double; atime: Double);
function GetAxisTrajPoint(R: LongInt; i: LongInt; idx: LongInt): TAxisPoint;
procedure SetAxisTrajPoint(R: LongInt; i: LongInt; idx: LongInt; const LP: TAxisPoint);
procedure AddAxisTrajPoint(R: LongInt; i: LongInt; const LP: TAxisPoint);
procedure DelAxisTrajPoint(R: LongInt; i: LongInt; idx: LongInt);
function CountAxisTrajPoints(R: LongInt; i: LongInt): LongInt;
procedure ClearAxisTrajPoints(R: LongInt; i: LongInt);
procedure SetTrailColor(T: LongInt; Red: Byte; Green: Byte; Blue: Byte);
procedure AddTrailNode(T: LongInt; x: Double; y: Double; z: Double);
procedure DelTrailNode(T: LongInt);
procedure ClearTrail(T: LongInt);
function KeyPressed(k: LongInt): Boolean;
procedure ClearAStarMap();
procedure SetupAStarMap(xi: LongInt; yi: LongInt; xt: LongInt; yt: LongInt; nEucliDistK: Double);
procedure AddAStarObstacleCircle(xc: Double; yc: Double; r: Double);
procedure AddAStarObstacleRect(xi: Double; yi: Double; xf: Double; yf: Double);
procedure CalcAStarPath();
function GetAStarPathPoint(i: LongInt): TPoint;
function GetAStarPathCount(): LongInt;
procedure ChartSeriesAddXY(ChartIndex: LongInt; SeriesIndex: LongInt; X: Double; Y: Double);
procedure ChartSeriesClear(ChartIndex: LongInt; SeriesIndex: LongInt);
procedure ChartSetAxisMinMax(ChartIndex: LongInt; Xmin: Double; Xmax: Double; Ymin: Double; Ymax: Double);
procedure ChartSeriesSetColor(ChartIndex: LongInt; SeriesIndex: LongInt; newColor: LongInt);
function ChartSeriesGetCount(ChartIndex: LongInt): LongInt;
procedure ChartSeriesSetCount(ChartIndex: LongInt; SeriesCount: LongInt);
function ChartSeriesCreate(ChartIndex: LongInt): LongInt;
procedure ChartSeriesDeleteAll(ChartIndex: LongInt);
function ReadComPort(): string;
procedure WriteComPort(s: string);
procedure SetRCValue(r: LongInt; c: LongInt; s: string);
function GetRCValue(r: LongInt; c: LongInt): Double;
function GetRCText(r: LongInt; c: LongInt): string;
function RCButtonPressed(r: LongInt; c: LongInt): Boolean;
function RangeToMatrix(r: LongInt; c: LongInt; rows: LongInt; cols: LongInt): Matrix;
procedure MatrixToRange(r: LongInt; c: LongInt; const M: Matrix);
procedure MatrixToRangeF(r: LongInt; c: LongInt; const M: Matrix; FormatString: string);
procedure ClearButtons();
procedure RefreshSheets();
procedure CloseSimTwo();
procedure SetRCBackColor(r: LongInt; c: LongInt; newColor: LongInt);
function getModbusCoil(bit_addr: LongInt): Boolean;
function getModbusInput(bit_addr: LongInt): Boolean;
procedure setModbusCoil(bit_addr: LongInt; new_state: Boolean);
procedure setModbusInput(bit_addr: LongInt; new_state: Boolean);
function GetCameraPixel(X: LongInt; Y: LongInt): TRGBAColor;

{ The host's own. }
function GetSceneConstant(constantName: string; defaultValue: Double): Double;
function ScriptPeriod: Double;
procedure WriteLn(S: string);
function GetTickCount: LongWord;
function random01: Double;
procedure Randomize;

{ The script socket (spec §4.1-4.2). }
procedure WriteUDPData(ToIP: string; ToPort: LongInt; s: string);
function ReadUDPData: string;
function ReadUDPPacket: string;
function GetUDPPacketCount: LongInt;

{ host: the lock-step loop, called once by the host program with the script's procedures }
procedure HostRun(Init, Control: TScriptProc);

implementation

const
  OwedCalls = 3;  // calls whose datagrams are waited for (ReceiveBeforeCall)
  DegradedWaitMs = 100;

var
  constNames, constValues: TStringList;
  period: Double = 0.04;
  physicsDt: Double = 0.001;
  calls: LongInt = 0;
  simTime: Double = 0;  // s of simulated time at this Control call (the sim's "step T")
  reply: TStringList;  // what this Control call answers, line by line
  udpSocket: LongInt = -1;
  udpWaitMs: LongInt = 0;
  sentLastCall, sentThisCall: LongInt;
  owed: array[0..OwedCalls - 1] of LongInt;  // replies still owed; [0]: to the last call
  degraded: Boolean = False;
  vainCalls: LongInt = 0;  // calls in a row whose wait was in vain
  udpStream: string;  // ReadUDPData's byte stream
  udpPackets: TStringList;  // ReadUDPPacket's list, oldest first

{ --- the link to the Python sim ------------------------------------------------------------- }

function Hex(const s: string): string;
const
  Digits: array[0..15] of Char = '0123456789ABCDEF';
var
  i: LongInt;
begin
  SetLength(Result, 2 * Length(s));
  for i := 1 to Length(s) do
  begin
    Result[2 * i - 1] := Digits[Ord(s[i]) shr 4];
    Result[2 * i] := Digits[Ord(s[i]) and 15];
  end;
  if Result = '' then
    Result := '-';  // an empty field would vanish between spaces
end;

function Unhex(const s: string): string;
var
  i: LongInt;
begin
  Result := '';
  if s = '-' then
    Exit;
  SetLength(Result, Length(s) div 2);
  for i := 1 to Length(s) div 2 do
    Result[i] := Chr(StrToInt('$' + Copy(s, 2 * i - 1, 2)));
end;

procedure Fail(const msg: string);
begin
  raise Exception.Create(msg);
end;

procedure Send(const line: string);
begin
  System.WriteLn(Output, line);
end;

{ The link broke (the sim went away, or said something this host does not know): nothing
  sensible is left to do. }
procedure LinkFatal(const msg: string);
begin
  Send('fatal ' + Hex(msg));
  Flush(Output);
  Halt(1);
end;

function Words(const line: string): TStringList;
begin
  Result := TStringList.Create;
  Result.Delimiter := ' ';
  Result.StrictDelimiter := True;
  Result.DelimitedText := line;
end;

function Bool(b: Boolean): string;
begin
  if b then
    Result := '1'
  else
    Result := '0';
end;

function ArgWord(const v: TVarRec): string;
begin
  case v.VType of
    vtInteger: Result := IntToStr(v.VInteger);
    vtInt64: Result := IntToStr(v.VInt64^);
    vtQWord: Result := IntToStr(v.VQWord^);
    vtExtended: Result := NumberToWire(v.VExtended^);
    vtCurrency: Result := NumberToWire(v.VCurrency^);
    vtBoolean: Result := Bool(v.VBoolean);
    vtChar: Result := Hex(v.VChar);
    vtWideChar: Result := Hex(AnsiString(WideString(v.VWideChar)));
    vtString: Result := Hex(v.VString^);
    vtAnsiString: Result := Hex(AnsiString(v.VAnsiString));
    vtUnicodeString: Result := Hex(AnsiString(UnicodeString(v.VUnicodeString)));
    vtPChar: Result := Hex(StrPas(v.VPChar));
  else
    Result := '';
    LinkFatal('an argument of a type the link does not carry');
  end;
end;

{ One call to the sim: its answer's words (the caller frees them). An "err" answer raises
  the sim's message in the script, which stops it as SimTwo stops a script. }
function Call(const name: string; const args: array of const): TStringList;
var
  line: string;
  i: LongInt;
begin
  line := 'call ' + name;
  for i := 0 to High(args) do
    line := line + ' ' + ArgWord(args[i]);
  Send(line);
  Flush(Output);
  if EOF(Input) then
    LinkFatal('the sim closed the link during ' + name);
  System.ReadLn(Input, line);
  if Copy(line, 1, 4) = 'err ' then
    raise Exception.Create(Unhex(Copy(line, 5, MaxInt)));
  if (line <> 'ret') and (Copy(line, 1, 4) <> 'ret ') then
    LinkFatal(name + ': expected "ret", got "' + line + '"');
  Result := Words(Copy(line, 5, MaxInt));
end;

procedure CallProc(const name: string; const args: array of const);
begin
  Call(name, args).Free;
end;

function RetD(w: TStringList): Double;
begin
  try
    Result := WireNumber(w[0]);
  finally
    w.Free;
  end;
end;

function RetI(w: TStringList): LongInt;
begin
  try
    Result := StrToInt(w[0]);
  finally
    w.Free;
  end;
end;

function RetB(w: TStringList): Boolean;
begin
  try
    Result := w[0] = '1';
  finally
    w.Free;
  end;
end;

function RetS(w: TStringList): string;
begin
  try
    Result := Unhex(w[0]);
  finally
    w.Free;
  end;
end;

function RetM(w: TStringList): Matrix;
begin
  try
    Result := MatrixFromWire(Unhex(w[0]));
  finally
    w.Free;
  end;
end;

function RetState2D(w: TStringList): TState2D;
begin
  try
    Result.x := WireNumber(w[0]);
    Result.y := WireNumber(w[1]);
    Result.angle := WireNumber(w[2]);
  finally
    w.Free;
  end;
end;

function RetPoint3D(w: TStringList): TPoint3D;
begin
  try
    Result.x := WireNumber(w[0]);
    Result.y := WireNumber(w[1]);
    Result.z := WireNumber(w[2]);
  finally
    w.Free;
  end;
end;

function RetRGBA(w: TStringList): TRGBAColor;
begin
  try
    Result.Red := StrToInt(w[0]);
    Result.Green := StrToInt(w[1]);
    Result.Blue := StrToInt(w[2]);
    Result.alpha := StrToInt(w[3]);
  finally
    w.Free;
  end;
end;

function RetAxisState(w: TStringList): TAxisState;
begin
  try
    Result.pos := WireNumber(w[0]);
    Result.vel := WireNumber(w[1]);
    Result.Torque := WireNumber(w[2]);
    Result.Vm := WireNumber(w[3]);
    Result.Im := WireNumber(w[4]);
  finally
    w.Free;
  end;
end;

function RetMotorPars(w: TStringList): TMotorPars;
begin
  try
    Result.Ri := WireNumber(w[0]);
    Result.Li := WireNumber(w[1]);
    Result.Ki := WireNumber(w[2]);
    Result.Vmax := WireNumber(w[3]);
    Result.Imax := WireNumber(w[4]);
    Result.GearRatio := WireNumber(w[5]);
    Result.simple := w[6] = '1';
    Result.active := w[7] = '1';
  finally
    w.Free;
  end;
end;

function RetControllerPars(w: TStringList): TMotorControllerPars;
begin
  try
    Result.Ki := WireNumber(w[0]);
    Result.Kd := WireNumber(w[1]);
    Result.Kp := WireNumber(w[2]);
    Result.Kf := WireNumber(w[3]);
  finally
    w.Free;
  end;
end;

function RetFrictionDef(w: TStringList): TFrictionDef;
begin
  try
    Result.Bv := WireNumber(w[0]);
    Result.Fc := WireNumber(w[1]);
    Result.CoulombLimit := WireNumber(w[2]);
  finally
    w.Free;
  end;
end;

function RetAxisPoint(w: TStringList): TAxisPoint;
begin
  try
    Result.pos := WireNumber(w[0]);
    Result.speed := WireNumber(w[1]);
    Result.final_time := WireNumber(w[2]);
  finally
    w.Free;
  end;
end;

function RetGridPoint(w: TStringList): TPoint;
begin
  try
    Result.X := StrToInt(w[0]);
    Result.Y := StrToInt(w[1]);
  finally
    w.Free;
  end;
end;


// Records the script passes: their fields joined by ';', in SimTwo's order.
function AxisStateWire(const s: TAxisState): string;
begin
  Result := NumberToWire(s.pos) + ';' + NumberToWire(s.vel) + ';' + NumberToWire(s.Torque) + ';' + NumberToWire(s.Vm) + ';' + NumberToWire(s.Im);
end;

function MotorParsWire(const m: TMotorPars): string;
begin
  Result := NumberToWire(m.Ri) + ';' + NumberToWire(m.Li) + ';' + NumberToWire(m.Ki) + ';' + NumberToWire(m.Vmax) + ';' +
    NumberToWire(m.Imax) + ';' + NumberToWire(m.GearRatio) + ';' + Bool(m.simple) + ';' + Bool(m.active);
end;

function AxisPointWire(const p: TAxisPoint): string;
begin
  Result := NumberToWire(p.pos) + ';' + NumberToWire(p.speed) + ';' + NumberToWire(p.final_time);
end;

{ --- the sim's functions ------------------------------------------------------------------ }

procedure SetRobotPos(R: LongInt; x: Double; y: Double; z: Double; teta: Double);
begin
  CallProc('SetRobotPos', [R, x, y, z, teta]);
end;

function GetRobotIndex(ID: string): LongInt;
begin
  Result := RetI(Call('GetRobotIndex', [ID]));
end;

function GetRobotPos2D(R: LongInt): TState2D;
begin
  Result := RetState2D(Call('GetRobotPos2D', [R]));
end;

function GetRobotVel2D(R: LongInt): TState2D;
begin
  Result := RetState2D(Call('GetRobotVel2D', [R]));
end;

function GetRobotCenterOfMass(R: LongInt): TPoint3D;
begin
  Result := RetPoint3D(Call('GetRobotCenterOfMass', [R]));
end;

function GetSolidIndex(R: LongInt; ID: string): LongInt;
begin
  Result := RetI(Call('GetSolidIndex', [R, ID]));
end;

procedure SetSolidMass(R: LongInt; i: LongInt; nmass: Double);
begin
  CallProc('SetSolidMass', [R, i, nmass]);
end;

function GetSolidMass(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetSolidMass', [R, i]));
end;

function GetSolidCenterOfMass(R: LongInt; i: LongInt): TPoint3D;
begin
  Result := RetPoint3D(Call('GetSolidCenterOfMass', [R, i]));
end;

procedure SetSolidPos(R: LongInt; i: LongInt; x: Double; y: Double; z: Double);
begin
  CallProc('SetSolidPos', [R, i, x, y, z]);
end;

procedure SetSolidPosMat(R: LongInt; i: LongInt; const P: Matrix);
begin
  CallProc('SetSolidPosMat', [R, i, MatrixToWire(P)]);
end;

procedure SetSolidRotationMat(R: LongInt; i: LongInt; const Rot: Matrix);
begin
  CallProc('SetSolidRotationMat', [R, i, MatrixToWire(Rot)]);
end;

procedure SetSolidLinearVel(R: LongInt; i: LongInt; x: Double; y: Double; z: Double);
begin
  CallProc('SetSolidLinearVel', [R, i, x, y, z]);
end;

procedure SetSolidAngularVel(R: LongInt; i: LongInt; x: Double; y: Double; z: Double);
begin
  CallProc('SetSolidAngularVel', [R, i, x, y, z]);
end;

function GetSolidPos(R: LongInt; i: LongInt): TPoint3D;
begin
  Result := RetPoint3D(Call('GetSolidPos', [R, i]));
end;

function GetSolidLinearVel(R: LongInt; i: LongInt): TPoint3D;
begin
  Result := RetPoint3D(Call('GetSolidLinearVel', [R, i]));
end;

function GetSolidPosMat(R: LongInt; i: LongInt): Matrix;
begin
  Result := RetM(Call('GetSolidPosMat', [R, i]));
end;

function GetSolidLinearVelMat(R: LongInt; i: LongInt): Matrix;
begin
  Result := RetM(Call('GetSolidLinearVelMat', [R, i]));
end;

function GetSolidRotMat(R: LongInt; i: LongInt): Matrix;
begin
  Result := RetM(Call('GetSolidRotMat', [R, i]));
end;

function GetSolidAgularVelMat(R: LongInt; i: LongInt): Matrix;
begin
  Result := RetM(Call('GetSolidAgularVelMat', [R, i]));
end;

function GetSolidTag(R: LongInt; i: LongInt): string;
begin
  Result := RetS(Call('GetSolidTag', [R, i]));
end;

procedure SetSolidTag(R: LongInt; i: LongInt; newTag: string);
begin
  CallProc('SetSolidTag', [R, i, newTag]);
end;

function GetShellTag(R: LongInt; i: LongInt): string;
begin
  Result := RetS(Call('GetShellTag', [R, i]));
end;

procedure SetShellTag(R: LongInt; i: LongInt; newTag: string);
begin
  CallProc('SetShellTag', [R, i, newTag]);
end;

function GetRobotX(R: LongInt): Double;
begin
  Result := RetD(Call('GetRobotX', [R]));
end;

function GetRobotY(R: LongInt): Double;
begin
  Result := RetD(Call('GetRobotY', [R]));
end;

function GetRobotTheta(R: LongInt): Double;
begin
  Result := RetD(Call('GetRobotTheta', [R]));
end;

function GetRobotVx(R: LongInt): Double;
begin
  Result := RetD(Call('GetRobotVx', [R]));
end;

function GetRobotVy(R: LongInt): Double;
begin
  Result := RetD(Call('GetRobotVy', [R]));
end;

function GetRobotW(R: LongInt): Double;
begin
  Result := RetD(Call('GetRobotW', [R]));
end;

function GetSolidX(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetSolidX', [R, i]));
end;

function GetSolidY(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetSolidY', [R, i]));
end;

function GetSolidZ(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetSolidZ', [R, i]));
end;

function GetSolidTheta(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetSolidTheta', [R, i]));
end;

function GetSolidVx(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetSolidVx', [R, i]));
end;

function GetSolidVy(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetSolidVy', [R, i]));
end;

function GetSolidVz(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetSolidVz', [R, i]));
end;

function GetSolidColor(R: LongInt; i: LongInt): TRGBAColor;
begin
  Result := RetRGBA(Call('GetSolidColor', [R, i]));
end;

procedure SetSolidColor(R: LongInt; I: LongInt; Red: Byte; Green: Byte; Blue: Byte);
begin
  CallProc('SetSolidColor', [R, I, Red, Green, Blue]);
end;

procedure SetSolidSurfaceFriction(R: LongInt; i: LongInt; mu: Double; mu2: Double);
begin
  CallProc('SetSolidSurfaceFriction', [R, i, mu, mu2]);
end;

procedure SetSolidForce(R: LongInt; i: LongInt; Fx: Double; Fy: Double; Fz: Double);
begin
  CallProc('SetSolidForce', [R, i, Fx, Fy, Fz]);
end;

function GetSolidSize(R: LongInt; i: LongInt): TPoint3D;
begin
  Result := RetPoint3D(Call('GetSolidSize', [R, i]));
end;

procedure SetSolidSize(R: LongInt; i: LongInt; x: Double; y: Double; z: Double);
begin
  CallProc('SetSolidSize', [R, i, x, y, z]);
end;

function GetGlobalSensorIndex(ID: string): LongInt;
begin
  Result := RetI(Call('GetGlobalSensorIndex', [ID]));
end;

function GetGlobalSensorVal(i: LongInt): Double;
begin
  Result := RetD(Call('GetGlobalSensorVal', [i]));
end;

function GetGlobalSensorValues(i: LongInt): Matrix;
begin
  Result := RetM(Call('GetGlobalSensorValues', [i]));
end;

procedure SetGlobalSensorVin(i: LongInt; Vin: Byte);
begin
  CallProc('SetGlobalSensorVin', [i, Vin]);
end;

procedure SetSensorVin(R: LongInt; i: LongInt; Vin: Byte);
begin
  CallProc('SetSensorVin', [R, i, Vin]);
end;

function GetSensorIndex(R: LongInt; ID: string): LongInt;
begin
  Result := RetI(Call('GetSensorIndex', [R, ID]));
end;

function GetSensorVal(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetSensorVal', [R, i]));
end;

procedure SetSensorColor(R: LongInt; i: LongInt; Red: Byte; Green: Byte; Blue: Byte);
begin
  CallProc('SetSensorColor', [R, i, Red, Green, Blue]);
end;

function GetSensorValues(R: LongInt; i: LongInt): Matrix;
begin
  Result := RetM(Call('GetSensorValues', [R, i]));
end;

function GetThingIndex(ID: string): LongInt;
begin
  Result := RetI(Call('GetThingIndex', [ID]));
end;

function GetThingsCount(): LongInt;
begin
  Result := RetI(Call('GetThingsCount', []));
end;

function GetThingColor(T: LongInt; c: LongInt): TRGBAColor;
begin
  Result := RetRGBA(Call('GetThingColor', [T, c]));
end;

procedure SetThingColor(T: LongInt; c: LongInt; Red: Byte; Green: Byte; Blue: Byte);
begin
  CallProc('SetThingColor', [T, c, Red, Green, Blue]);
end;

function GetThingPos(T: LongInt): TPoint3D;
begin
  Result := RetPoint3D(Call('GetThingPos', [T]));
end;

procedure SetThingPos(T: LongInt; x: Double; y: Double; z: Double);
begin
  CallProc('SetThingPos', [T, x, y, z]);
end;

function GetThingRotMat(T: LongInt): Matrix;
begin
  Result := RetM(Call('GetThingRotMat', [T]));
end;

procedure SetThingRotationMat(T: LongInt; const Rot: Matrix);
begin
  CallProc('SetThingRotationMat', [T, MatrixToWire(Rot)]);
end;

function GetThingAgularVelMat(T: LongInt): Matrix;
begin
  Result := RetM(Call('GetThingAgularVelMat', [T]));
end;

function GetThingSize(T: LongInt): TPoint3D;
begin
  Result := RetPoint3D(Call('GetThingSize', [T]));
end;

procedure SetThingSize(T: LongInt; x: Double; y: Double; z: Double);
begin
  CallProc('SetThingSize', [T, x, y, z]);
end;

function AddThingBox(ID: string; mass: Double; posx: Double; posY: Double; posZ: Double; sizeX: Double; sizeY: Double; sizeZ: Double; rgb24: LongInt): LongInt;
begin
  Result := RetI(Call('AddThingBox', [ID, mass, posx, posY, posZ, sizeX, sizeY, sizeZ, rgb24]));
end;

function AddThingSphere(ID: string; mass: Double; posX: Double; posY: Double; posZ: Double; radius: Double; rgb24: LongInt): LongInt;
begin
  Result := RetI(Call('AddThingSphere', [ID, mass, posX, posY, posZ, radius, rgb24]));
end;

function AddThingCylinder(ID: string; mass: Double; posx: Double; posY: Double; posZ: Double; radius: Double; len: Double; rgb24: LongInt): LongInt;
begin
  Result := RetI(Call('AddThingCylinder', [ID, mass, posx, posY, posZ, radius, len, rgb24]));
end;

function DeleteThing(ID: string): LongInt;
begin
  Result := RetI(Call('DeleteThing', [ID]));
end;

procedure MeshThing(ID: string; MeshFile: string; MeshShadowFile: string; MeshScale: Double; MeshCastsShadows: Boolean);
begin
  CallProc('MeshThing', [ID, MeshFile, MeshShadowFile, MeshScale, MeshCastsShadows]);
end;

procedure SetThingForce(T: LongInt; Fx: Double; Fy: Double; Fz: Double);
begin
  CallProc('SetThingForce', [T, Fx, Fy, Fz]);
end;

procedure SetThingForceAtRelPos(T: LongInt; Fx: Double; Fy: Double; Fz: Double; Px: Double; Py: Double; Pz: Double);
begin
  CallProc('SetThingForceAtRelPos', [T, Fx, Fy, Fz, Px, Py, Pz]);
end;

procedure SetThingRelForce(T: LongInt; Fx: Double; Fy: Double; Fz: Double);
begin
  CallProc('SetThingRelForce', [T, Fx, Fy, Fz]);
end;

procedure SetThingRelForceAtRelPos(T: LongInt; Fx: Double; Fy: Double; Fz: Double; Px: Double; Py: Double; Pz: Double);
begin
  CallProc('SetThingRelForceAtRelPos', [T, Fx, Fy, Fz, Px, Py, Pz]);
end;

procedure SetThingSurfaceMu(T: LongInt; mu: Double; mu2: Double);
begin
  CallProc('SetThingSurfaceMu', [T, mu, mu2]);
end;

function GetThingSpeed(T: LongInt): TPoint3D;
begin
  Result := RetPoint3D(Call('GetThingSpeed', [T]));
end;

procedure SetThingSpeed(T: LongInt; vx: Double; vy: Double; vz: Double);
begin
  CallProc('SetThingSpeed', [T, vx, vy, vz]);
end;

procedure SetThingLinearVel(T: LongInt; x: Double; y: Double; z: Double);
begin
  CallProc('SetThingLinearVel', [T, x, y, z]);
end;

procedure SetThingAngularVel(T: LongInt; x: Double; y: Double; z: Double);
begin
  CallProc('SetThingAngularVel', [T, x, y, z]);
end;

function GetThingAngularVel(T: LongInt): TPoint3D;
begin
  Result := RetPoint3D(Call('GetThingAngularVel', [T]));
end;

procedure ClearThings();
begin
  CallProc('ClearThings', []);
end;

function GetShellPos(R: LongInt; i: LongInt): TPoint3D;
begin
  Result := RetPoint3D(Call('GetShellPos', [R, i]));
end;

procedure SetShellColor(R: LongInt; i: LongInt; Red: Byte; Green: Byte; Blue: Byte);
begin
  CallProc('SetShellColor', [R, i, Red, Green, Blue]);
end;

function GetShellColor(R: LongInt; i: LongInt): TRGBAColor;
begin
  Result := RetRGBA(Call('GetShellColor', [R, i]));
end;

function GetObstacleIndex(ID: string): LongInt;
begin
  Result := RetI(Call('GetObstacleIndex', [ID]));
end;

procedure SetObstacleColor(I: LongInt; Red: Byte; Green: Byte; Blue: Byte);
begin
  CallProc('SetObstacleColor', [I, Red, Green, Blue]);
end;

function GetObstacleColor(I: LongInt): TRGBAColor;
begin
  Result := RetRGBA(Call('GetObstacleColor', [I]));
end;

function GetObstaclePos(T: LongInt): TPoint3D;
begin
  Result := RetPoint3D(Call('GetObstaclePos', [T]));
end;

procedure SetObstaclePos(T: LongInt; x: Double; y: Double; z: Double);
begin
  CallProc('SetObstaclePos', [T, x, y, z]);
end;

function GetObstacleRotMat(T: LongInt): Matrix;
begin
  Result := RetM(Call('GetObstacleRotMat', [T]));
end;

procedure SetObstacleRotationMat(T: LongInt; const Rot: Matrix);
begin
  CallProc('SetObstacleRotationMat', [T, MatrixToWire(Rot)]);
end;

function AddOBstacleBox(ID: string; posx: Double; posY: Double; posZ: Double; sizeX: Double; sizeY: Double; sizeZ: Double; rgb24: LongInt): LongInt;
begin
  Result := RetI(Call('AddOBstacleBox', [ID, posx, posY, posZ, sizeX, sizeY, sizeZ, rgb24]));
end;

function DeleteObstacle(ID: string): LongInt;
begin
  Result := RetI(Call('DeleteObstacle', [ID]));
end;

procedure ClearObstacles();
begin
  CallProc('ClearObstacles', []);
end;

function GetAxisOdo(R: LongInt; i: LongInt): LongInt;
begin
  Result := RetI(Call('GetAxisOdo', [R, i]));
end;

function GetAxisState(R: LongInt; i: LongInt): TAxisState;
begin
  Result := RetAxisState(Call('GetAxisState', [R, i]));
end;

function GetAxisPos(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetAxisPos', [R, i]));
end;

function GetAxisSpeed(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetAxisSpeed', [R, i]));
end;

function GetAxisTorque(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetAxisTorque', [R, i]));
end;

function GetAxisI(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetAxisI', [R, i]));
end;

function GetAxisU(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetAxisU', [R, i]));
end;

function GetAxisUIPower(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetAxisUIPower', [R, i]));
end;

function GetAxisTWPower(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetAxisTWPower', [R, i]));
end;

function GetAxisStateRef(R: LongInt; i: LongInt): TAxisState;
begin
  Result := RetAxisState(Call('GetAxisStateRef', [R, i]));
end;

function GetAxisPosRef(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetAxisPosRef', [R, i]));
end;

function GetAxisSpeedRef(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetAxisSpeedRef', [R, i]));
end;

function GetAxisMotorSpeed(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetAxisMotorSpeed', [R, i]));
end;

function GetAxisMotorPos(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetAxisMotorPos', [R, i]));
end;

function GetAxisMotorPosDeg(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetAxisMotorPosDeg', [R, i]));
end;

function GetAxisEnergy(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetAxisEnergy', [R, i]));
end;

procedure ResetAxisEnergy(R: LongInt; i: LongInt);
begin
  CallProc('ResetAxisEnergy', [R, i]);
end;

procedure SetMotorPars(R: LongInt; i: LongInt; const aMotorPars: TMotorPars);
begin
  CallProc('SetMotorPars', [R, i, MotorParsWire(aMotorPars)]);
end;

function GetMotorPars(R: LongInt; i: LongInt): TMotorPars;
begin
  Result := RetMotorPars(Call('GetMotorPars', [R, i]));
end;

procedure SetMotorControllerPars(R: LongInt; i: LongInt; nKi: Double; nKd: Double; nKp: Double; nKf: Double);
begin
  CallProc('SetMotorControllerPars', [R, i, nKi, nKd, nKp, nKf]);
end;

function GetMotorControllerPars(R: LongInt; i: LongInt): TMotorControllerPars;
begin
  Result := RetControllerPars(Call('GetMotorControllerPars', [R, i]));
end;

procedure SetMotorControllerMode(R: LongInt; i: LongInt; newMode: string);
begin
  CallProc('SetMotorControllerMode', [R, i, newMode]);
end;

function GetMotorControllerMode(R: LongInt; i: LongInt): string;
begin
  Result := RetS(Call('GetMotorControllerMode', [R, i]));
end;

procedure SetMotorControllerState(R: LongInt; i: LongInt; newState: Boolean);
begin
  CallProc('SetMotorControllerState', [R, i, newState]);
end;

function GetMotorControllerState(R: LongInt; i: LongInt): Boolean;
begin
  Result := RetB(Call('GetMotorControllerState', [R, i]));
end;

procedure SetMotorActive(R: LongInt; i: LongInt; nState: Boolean);
begin
  CallProc('SetMotorActive', [R, i, nState]);
end;

function IsMotorActive(R: LongInt; i: LongInt): Boolean;
begin
  Result := RetB(Call('IsMotorActive', [R, i]));
end;

procedure SetFrictionDef(R: LongInt; i: LongInt; nBv: Double; nFc: Double; nCoulombLimit: Double);
begin
  CallProc('SetFrictionDef', [R, i, nBv, nFc, nCoulombLimit]);
end;

function GetFrictionDef(R: LongInt; i: LongInt): TFrictionDef;
begin
  Result := RetFrictionDef(Call('GetFrictionDef', [R, i]));
end;

procedure SetBeltSpeed(R: LongInt; i: LongInt; nSpeed: Double);
begin
  CallProc('SetBeltSpeed', [R, i, nSpeed]);
end;

function GetBeltSpeed(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetBeltSpeed', [R, i]));
end;

procedure SetAxisSpring(R: LongInt; i: LongInt; k: Double; ZeroPos: Double);
begin
  CallProc('SetAxisSpring', [R, i, k, ZeroPos]);
end;

procedure SetAxisStateRef(R: LongInt; i: LongInt; const aState: TAxisState);
begin
  CallProc('SetAxisStateRef', [R, i, AxisStateWire(aState)]);
end;

procedure SetAxisPosRef(R: LongInt; i: LongInt; aPos: Double);
begin
  CallProc('SetAxisPosRef', [R, i, aPos]);
end;

procedure SetAxisSpeedRef(R: LongInt; i: LongInt; aSpeed: Double);
begin
  CallProc('SetAxisSpeedRef', [R, i, aSpeed]);
end;

procedure SetAxisVoltageRef(R: LongInt; i: LongInt; aVoltage: Double);
begin
  CallProc('SetAxisVoltageRef', [R, i, aVoltage]);
end;

procedure SetAxisTorqueRef(R: LongInt; i: LongInt; aTorque: Double);
begin
  CallProc('SetAxisTorqueRef', [R, i, aTorque]);
end;

function GetAxisPosDeg(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetAxisPosDeg', [R, i]));
end;

function GetAxisSpeedDeg(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetAxisSpeedDeg', [R, i]));
end;

function GetAxisPosRefDeg(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetAxisPosRefDeg', [R, i]));
end;

function GetAxisSpeedRefDeg(R: LongInt; i: LongInt): Double;
begin
  Result := RetD(Call('GetAxisSpeedRefDeg', [R, i]));
end;

function GetAxisIndex(R: LongInt; ID: string; i: LongInt): LongInt;
begin
  Result := RetI(Call('GetAxisIndex', [R, ID, i]));
end;

procedure LoadJointWayPoints(r: LongInt; JointPointsFileName: string);
begin
  CallProc('LoadJointWayPoints', [r, JointPointsFileName]);
end;

procedure SaveJointWayPoints(r: LongInt; JointPointsFileName: string);
begin
  CallProc('SaveJointWayPoints', [r, JointPointsFileName]);
end;

function CountJointWayPoints(R: LongInt; i: LongInt): LongInt;
begin
  Result := RetI(Call('CountJointWayPoints', [R, i]));
end;

function GetJointWayPoint(R: LongInt; i: LongInt; idx: LongInt): TAxisPoint;
begin
  Result := RetAxisPoint(Call('GetJointWayPoint', [R, i, idx]));
end;

procedure SetJointWayPoint(R: LongInt; i: LongInt; idx: LongInt; apos: Double; aspeed: Double; atime: Double);
begin
  CallProc('SetJointWayPoint', [R, i, idx, apos, aspeed, atime]);
end;

function GetAxisTrajPoint(R: LongInt; i: LongInt; idx: LongInt): TAxisPoint;
begin
  Result := RetAxisPoint(Call('GetAxisTrajPoint', [R, i, idx]));
end;

procedure SetAxisTrajPoint(R: LongInt; i: LongInt; idx: LongInt; const LP: TAxisPoint);
begin
  CallProc('SetAxisTrajPoint', [R, i, idx, AxisPointWire(LP)]);
end;

procedure AddAxisTrajPoint(R: LongInt; i: LongInt; const LP: TAxisPoint);
begin
  CallProc('AddAxisTrajPoint', [R, i, AxisPointWire(LP)]);
end;

procedure DelAxisTrajPoint(R: LongInt; i: LongInt; idx: LongInt);
begin
  CallProc('DelAxisTrajPoint', [R, i, idx]);
end;

function CountAxisTrajPoints(R: LongInt; i: LongInt): LongInt;
begin
  Result := RetI(Call('CountAxisTrajPoints', [R, i]));
end;

procedure ClearAxisTrajPoints(R: LongInt; i: LongInt);
begin
  CallProc('ClearAxisTrajPoints', [R, i]);
end;

procedure SetTrailColor(T: LongInt; Red: Byte; Green: Byte; Blue: Byte);
begin
  CallProc('SetTrailColor', [T, Red, Green, Blue]);
end;

procedure AddTrailNode(T: LongInt; x: Double; y: Double; z: Double);
begin
  CallProc('AddTrailNode', [T, x, y, z]);
end;

procedure DelTrailNode(T: LongInt);
begin
  CallProc('DelTrailNode', [T]);
end;

procedure ClearTrail(T: LongInt);
begin
  CallProc('ClearTrail', [T]);
end;

function KeyPressed(k: LongInt): Boolean;
begin
  Result := RetB(Call('KeyPressed', [k]));
end;

procedure ClearAStarMap();
begin
  CallProc('ClearAStarMap', []);
end;

procedure SetupAStarMap(xi: LongInt; yi: LongInt; xt: LongInt; yt: LongInt; nEucliDistK: Double);
begin
  CallProc('SetupAStarMap', [xi, yi, xt, yt, nEucliDistK]);
end;

procedure AddAStarObstacleCircle(xc: Double; yc: Double; r: Double);
begin
  CallProc('AddAStarObstacleCircle', [xc, yc, r]);
end;

procedure AddAStarObstacleRect(xi: Double; yi: Double; xf: Double; yf: Double);
begin
  CallProc('AddAStarObstacleRect', [xi, yi, xf, yf]);
end;

procedure CalcAStarPath();
begin
  CallProc('CalcAStarPath', []);
end;

function GetAStarPathPoint(i: LongInt): TPoint;
begin
  Result := RetGridPoint(Call('GetAStarPathPoint', [i]));
end;

function GetAStarPathCount(): LongInt;
begin
  Result := RetI(Call('GetAStarPathCount', []));
end;

procedure ChartSeriesAddXY(ChartIndex: LongInt; SeriesIndex: LongInt; X: Double; Y: Double);
begin
  CallProc('ChartSeriesAddXY', [ChartIndex, SeriesIndex, X, Y]);
end;

procedure ChartSeriesClear(ChartIndex: LongInt; SeriesIndex: LongInt);
begin
  CallProc('ChartSeriesClear', [ChartIndex, SeriesIndex]);
end;

procedure ChartSetAxisMinMax(ChartIndex: LongInt; Xmin: Double; Xmax: Double; Ymin: Double; Ymax: Double);
begin
  CallProc('ChartSetAxisMinMax', [ChartIndex, Xmin, Xmax, Ymin, Ymax]);
end;

procedure ChartSeriesSetColor(ChartIndex: LongInt; SeriesIndex: LongInt; newColor: LongInt);
begin
  CallProc('ChartSeriesSetColor', [ChartIndex, SeriesIndex, newColor]);
end;

function ChartSeriesGetCount(ChartIndex: LongInt): LongInt;
begin
  Result := RetI(Call('ChartSeriesGetCount', [ChartIndex]));
end;

procedure ChartSeriesSetCount(ChartIndex: LongInt; SeriesCount: LongInt);
begin
  CallProc('ChartSeriesSetCount', [ChartIndex, SeriesCount]);
end;

function ChartSeriesCreate(ChartIndex: LongInt): LongInt;
begin
  Result := RetI(Call('ChartSeriesCreate', [ChartIndex]));
end;

procedure ChartSeriesDeleteAll(ChartIndex: LongInt);
begin
  CallProc('ChartSeriesDeleteAll', [ChartIndex]);
end;

function ReadComPort(): string;
begin
  Result := RetS(Call('ReadComPort', []));
end;

procedure WriteComPort(s: string);
begin
  CallProc('WriteComPort', [s]);
end;

procedure SetRCValue(r: LongInt; c: LongInt; s: string);
begin
  CallProc('SetRCValue', [r, c, s]);
end;

function GetRCValue(r: LongInt; c: LongInt): Double;
begin
  Result := RetD(Call('GetRCValue', [r, c]));
end;

function GetRCText(r: LongInt; c: LongInt): string;
begin
  Result := RetS(Call('GetRCText', [r, c]));
end;

function RCButtonPressed(r: LongInt; c: LongInt): Boolean;
begin
  Result := RetB(Call('RCButtonPressed', [r, c]));
end;

function RangeToMatrix(r: LongInt; c: LongInt; rows: LongInt; cols: LongInt): Matrix;
begin
  Result := RetM(Call('RangeToMatrix', [r, c, rows, cols]));
end;

procedure MatrixToRange(r: LongInt; c: LongInt; const M: Matrix);
begin
  CallProc('MatrixToRange', [r, c, MatrixToWire(M)]);
end;

procedure MatrixToRangeF(r: LongInt; c: LongInt; const M: Matrix; FormatString: string);
begin
  CallProc('MatrixToRangeF', [r, c, MatrixToWire(M), FormatString]);
end;

procedure ClearButtons();
begin
  CallProc('ClearButtons', []);
end;

procedure RefreshSheets();
begin
  CallProc('RefreshSheets', []);
end;

procedure CloseSimTwo();
begin
  CallProc('CloseSimTwo', []);
end;

procedure SetRCBackColor(r: LongInt; c: LongInt; newColor: LongInt);
begin
  CallProc('SetRCBackColor', [r, c, newColor]);
end;

function getModbusCoil(bit_addr: LongInt): Boolean;
begin
  Result := RetB(Call('getModbusCoil', [bit_addr]));
end;

function getModbusInput(bit_addr: LongInt): Boolean;
begin
  Result := RetB(Call('getModbusInput', [bit_addr]));
end;

procedure setModbusCoil(bit_addr: LongInt; new_state: Boolean);
begin
  CallProc('setModbusCoil', [bit_addr, new_state]);
end;

procedure setModbusInput(bit_addr: LongInt; new_state: Boolean);
begin
  CallProc('setModbusInput', [bit_addr, new_state]);
end;

function GetCameraPixel(X: LongInt; Y: LongInt): TRGBAColor;
begin
  Result := RetRGBA(Call('GetCameraPixel', [X, Y]));
end;

{ --- the host's own ------------------------------------------------------------------------ }

function GetSceneConstant(constantName: string; defaultValue: Double): Double;
var
  i: LongInt;
begin
  i := constNames.IndexOf(UpperCase(constantName));
  if i < 0 then
    Result := defaultValue
  else
    Result := StrToFloat(constValues[i]);
end;

function ScriptPeriod: Double;
begin
  Result := period;
end;

procedure WriteLn(S: string);
begin
  reply.Add('log ' + Hex(S));
end;

function GetTickCount: LongWord;
begin
  // Simulated milliseconds, so that runs repeat; SimTwo gives the wall clock's.
  Result := Round(simTime * 1000);
end;

function random01: Double;
begin
  Result := System.Random;
end;

procedure Randomize;
begin
  // Kept seeded by the sim (its --seed), so that runs repeat.
end;

{ --- the script socket ------------------------------------------------------------------------- }

procedure WriteUDPData(ToIP: string; ToPort: LongInt; s: string);
var
  dest: TInetSockAddr;
  host: string;
begin
  if udpSocket < 0 then
    Exit;  // SimTwo with "UDP Connect" unticked: a silent no-op
  host := ToIP;
  if SameText(host, 'localhost') then
    host := '127.0.0.1';
  FillChar(dest, SizeOf(dest), 0);
  dest.sin_family := AF_INET;
  dest.sin_port := htons(Word(ToPort));
  dest.sin_addr := StrToNetAddr(host);
  if (dest.sin_addr.s_addr = 0) and (host <> '0.0.0.0') then
    Fail(Format('WriteUDPData: %s is not an IPv4 address', [ToIP]));
  if fpSendTo(udpSocket, PChar(s), Length(s), 0, @dest, SizeOf(dest)) < 0 then
    Exit;  // as lNet's SendMessage: a datagram the system refuses is not sent, silently
  Inc(sentThisCall);
  reply.Add(Format('sent %s %d %s', [host, ToPort, Hex(s)]));
end;

function ReadUDPData: string;
begin
  Result := udpStream;
  udpStream := '';
end;

function ReadUDPPacket: string;
begin
  Result := '';
  if udpPackets.Count > 0 then
  begin
    Result := udpPackets[0];
    udpPackets.Delete(0);
  end;
end;

function GetUDPPacketCount: LongInt;
begin
  Result := udpPackets.Count;
end;

procedure OpenSocket(const address: string; port: LongInt);
var
  addr: TInetSockAddr;
  len: TSockLen;
begin
  udpSocket := fpSocket(AF_INET, SOCK_DGRAM, 0);
  if udpSocket < 0 then
    Fail('cannot open a UDP socket');
  FillChar(addr, SizeOf(addr), 0);
  addr.sin_family := AF_INET;
  addr.sin_port := htons(Word(port));
  addr.sin_addr := StrToNetAddr(address);
  if fpBind(udpSocket, @addr, SizeOf(addr)) <> 0 then
    Fail(Format('cannot bind UDP %s:%d (error %d): is another script host or SimTwo using it?',
      [address, port, socketerror]));
  len := SizeOf(addr);
  fpGetSockName(udpSocket, @addr, @len);
  System.WriteLn(Output, 'udp ', address, ' ', ntohs(addr.sin_port));
end;

{ A datagram came: it answers the oldest datagram still owed a reply. }
procedure Pay;
var
  j: LongInt;
begin
  for j := OwedCalls - 1 downto 0 do
    if owed[j] > 0 then
    begin
      Dec(owed[j]);
      Exit;
    end;
end;

function OwedTotal: LongInt;
var
  j: LongInt;
begin
  Result := 0;
  for j := 0 to OwedCalls - 1 do
    Result := Result + owed[j];
end;

{ One datagram into both of SimTwo's buffers, if one is waiting within `timeoutMs`. }
function ReceiveOne(timeoutMs: LongInt): Boolean;
var
  fds: pollfd;
  buf: array[0..65535] of Char;
  n: ssize_t;
  s: string;
begin
  Result := False;
  fds.fd := udpSocket;
  fds.events := POLLIN;
  fds.revents := 0;
  if fpPoll(@fds, 1, timeoutMs) <= 0 then
    Exit;
  n := fpRecv(udpSocket, @buf[0], SizeOf(buf), 0);
  if n < 0 then
    Exit;
  Result := True;
  Pay;
  if n = 0 then
    Exit;  // SimTwo drops empty datagrams
  SetString(s, PChar(@buf[0]), n);
  udpStream := udpStream + s;
  udpPackets.Add(s);
  reply.Add('recv ' + Hex(s));
end;

{ What arrived before this Control call. In SimTwo the replies to the last call's datagrams
  arrive during the script period between the calls; here the sim does not wait for the
  wall clock, so the host waits (at most udpWaitMs) until every datagram the script sent in
  its last OwedCalls calls has had one reply, then takes whatever else is waiting. A reply
  that comes late still pays for its own datagram, so the next calls catch up. After a wait in
  vain the next waits are short (DegradedWaitMs) until one completes: a peer that never
  answers costs little. }
procedure ReceiveBeforeCall;
var
  j: LongInt;
  deadline: QWord;
  left: Int64;
  waitMs: LongInt;
begin
  if udpSocket < 0 then
    Exit;
  for j := OwedCalls - 1 downto 1 do
    owed[j] := owed[j - 1];  // replies owed for longer are given up
  owed[0] := sentLastCall;
  waitMs := udpWaitMs;
  if degraded and (waitMs > DegradedWaitMs) then
    waitMs := DegradedWaitMs;
  if vainCalls >= OwedCalls then
    waitMs := 0;  // a peer that never answers (or a send-only script) costs nothing more
  deadline := GetTickCount64 + QWord(waitMs);
  while OwedTotal > 0 do
  begin
    left := Int64(deadline) - Int64(GetTickCount64);
    if (left <= 0) or not ReceiveOne(left) then
      Break;
  end;
  while ReceiveOne(0) do
    ;
  if udpWaitMs > 0 then
  begin
    degraded := OwedTotal > 0;
    if degraded then
      Inc(vainCalls)
    else
      vainCalls := 0;
    if (owed[0] > 0) and (waitMs > 0) then
      reply.Add(Format('missing %d', [owed[0]]));
  end;
end;

{ --- the lock-step loop ------------------------------------------------------------------------ }

{ The set-up block: period, physics step, seed, socket, constants; ends with "go". }
procedure ReadSetup;
var
  line: string;
  w: TStringList;
  udpAddress: string;
  udpPort: LongInt;
begin
  udpPort := -1;
  udpAddress := '127.0.0.1';
  while not EOF(Input) do
  begin
    System.ReadLn(Input, line);
    w := Words(line);
    try
      if w.Count = 0 then
        Continue;
      if w[0] = 'go' then
        Break
      else if w[0] = 'period' then
        period := StrToFloat(w[1])
      else if w[0] = 'dt' then
        physicsDt := StrToFloat(w[1])
      else if w[0] = 'seed' then
        RandSeed := StrToInt(w[1])
      else if w[0] = 'udp' then
      begin
        udpAddress := w[1];
        udpPort := StrToInt(w[2]);
        udpWaitMs := StrToInt(w[3]);
      end
      else if w[0] = 'const' then
      begin
        constNames.Add(UpperCase(w[1]));
        constValues.Add(w[2]);
      end
      else
        Fail('set-up: unknown line "' + line + '"');
    finally
      w.Free;
    end;
  end;
  if udpPort >= 0 then
    OpenSocket(udpAddress, udpPort);
  Send('ready');
  Flush(Output);
end;

procedure HostRun(Init, Control: TScriptProc);
var
  line: string;
  stopped: Boolean;
  j: LongInt;
begin
  constNames := TStringList.Create;
  constValues := TStringList.Create;
  udpPackets := TStringList.Create;
  reply := TStringList.Create;
  try
    ReadSetup;
  except
    on E: Exception do
      LinkFatal(E.Message);
  end;
  stopped := False;
  sentLastCall := 0;
  // SimTwo runs scripts with every floating-point exception masked: 1/0 is Inf, not an error
  SetExceptionMask([exInvalidOp, exDenormalized, exZeroDivide, exOverflow, exUnderflow,
    exPrecision]);
  while not EOF(Input) do
  begin
    System.ReadLn(Input, line);
    if line = 'quit' then
      Break;
    if (Copy(line, 1, 5) <> 'step ') or not TryStrToFloat(Copy(line, 6, MaxInt), simTime) then
      LinkFatal('expected "step T", got "' + line + '"');
    reply.Clear;
    sentThisCall := 0;
    try
      ReceiveBeforeCall;
    except
      on E: Exception do
        LinkFatal('step: ' + E.Message);  // the link's fault, not the script's
    end;
    try
      if not stopped then
      begin
        // SimTwo runs Initialize before the first Control call after Run (spec §4.5).
        if (calls = 0) and Assigned(Init) then
          Init;
        Control;
      end;
    except
      on E: Exception do
      begin
        // SimTwo stops the script on a run-time exception, with the message.
        stopped := True;
        reply.Add('error ' + Hex(E.ClassName + ': ' + E.Message));
      end;
    end;
    Inc(calls);
    Time := calls * physicsDt;
    sentLastCall := sentThisCall;
    for j := 0 to reply.Count - 1 do
      Send(reply[j]);
    Send('done');
    Flush(Output);
  end;
  if udpSocket >= 0 then
    CloseSocket(udpSocket);
end;

initialization
  // SimTwo forces '.' as the decimal separator, and on Windows TStringList.Text ends every
  // line with CR LF: the scripts' datagrams are byte for byte SimTwo's.
  DefaultFormatSettings.DecimalSeparator := '.';
  DefaultTextLineBreakStyle := tlbsCRLF;
end.
