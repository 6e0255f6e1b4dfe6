{ SimTwo's script functions for the headless host, with SimTwo's names, signatures and meanings
  (simtwo-spec.md §4.1-4.6), over the lock-step link to the Python sim (docs/pascal.md).

  The Python sim sends the robots' state before each Control call on standard input; the host
  runs the script and answers on standard output with the references the script set, the
  script's WriteLn lines and the datagrams it sent and read. Only the functions a route script
  uses are here: a script that calls any other fails to compile, naming it. }
unit simtwohost;

{$mode delphi}{$H+}

interface

uses
  SysUtils, Classes, Math, BaseUnix, Sockets;

type
  TState2D = record
    x, y, angle: Double;
  end;

  TPoint3D = record
    x, y, z: Double;
  end;

  TScriptProc = procedure;

var
  // SimTwo's script variable: completed Control calls × the physics step (spec §4.5).
  Time: Double;

{ Robots: the pose of the main body, metres and radians in the world frame. }
function GetRobotIndex(ID: string): LongInt;
function GetRobotX(R: LongInt): Double;
function GetRobotY(R: LongInt): Double;
function GetRobotTheta(R: LongInt): Double;
function GetRobotPos2D(R: LongInt): TState2D;
function GetRobotVel2D(R: LongInt): TState2D;
function GetRobotVx(R: LongInt): Double;
function GetRobotVy(R: LongInt): Double;
function GetRobotW(R: LongInt): Double;
procedure SetRobotPos(R: LongInt; x: Double; y: Double; z: Double; teta: Double);
function GetSceneConstant(constantName: string; defaultValue: Double): Double;

{ Axes: references hold until the next Control call, then SimTwo resets them to 0. }
function GetAxisIndex(R: LongInt; ID: string; i: LongInt): LongInt;
procedure SetAxisVoltageRef(R: LongInt; i: LongInt; aVoltage: Double);
procedure SetAxisTorqueRef(R: LongInt; i: LongInt; aTorque: Double);
function GetAxisOdo(R: LongInt; i: LongInt): LongInt;
function GetAxisPos(R: LongInt; i: LongInt): Double;
function GetAxisSpeed(R: LongInt; i: LongInt): Double;
function GetAxisPosDeg(R: LongInt; i: LongInt): Double;
function GetAxisSpeedDeg(R: LongInt; i: LongInt): Double;
function GetAxisI(R: LongInt; i: LongInt): Double;
function GetAxisU(R: LongInt; i: LongInt): Double;

{ Utilities. }
function ScriptPeriod: Double;
procedure WriteLn(S: string);
function KeyPressed(k: LongInt): Boolean;
function GetTickCount: LongWord;
function NormalizeAngle(ang: Double): Double;
function DiffAngle(a1: Double; a2: Double): Double;
function ATan2(y: Double; x: Double): Double;
function Sat(a: Double; limit: Double): Double;
function Dist(x: Double; y: Double): Double;
function Sign(a: Double): Double;
function Deg(angle: Double): Double;
function Rad(angle: Double): Double;
function random01: Double;
procedure Randomize;

{ The script socket (spec §4.1-4.2). }
procedure WriteUDPData(ToIP: string; ToPort: LongInt; s: string);
function ReadUDPData: string;
function ReadUDPPacket: string;
function GetUDPPacketCount: LongInt;

{ The host's loop: called once by the host program with the script's procedures. }
procedure HostRun(Init, Control: TScriptProc);

implementation

const
  MaxRobots = 16;
  MaxAxes = 32;
  OwedCalls = 3;  // calls whose datagrams are waited for (ReceiveBeforeCall)
  DegradedWaitMs = 100;

type
  TAxis = record
    name: string;
    part: LongInt;
    pos, speed, current, volts: Double;
    odo: LongInt;
    voltsRef, torqueRef: Double;
    voltsSet, torqueSet: Boolean;
  end;

  TRobot = record
    name: string;
    pose, vel: TState2D;
    axisCount: LongInt;
    axes: array[0..MaxAxes - 1] of TAxis;
  end;

var
  robots: array[0..MaxRobots - 1] of TRobot;
  robotCount: LongInt = 0;
  constNames, constValues: TStringList;
  period: Double = 0.04;
  physicsDt: Double = 0.001;
  calls: LongInt = 0;
  reply: TStringList;  // what this Control call answers, line by line
  udpSocket: LongInt = -1;
  udpWaitMs: LongInt = 0;
  sentLastCall, sentThisCall: LongInt;
  owed: array[0..OwedCalls - 1] of LongInt;  // replies still owed; [0]: to the last call
  degraded: Boolean = False;
  udpStream: string;  // ReadUDPData's byte stream
  udpPackets: TStringList;  // ReadUDPPacket's list, oldest first

{ --- the link to the Python sim ------------------------------------------------------------- }

function Hex(const s: string): string;
var
  i: LongInt;
begin
  SetLength(Result, 2 * Length(s));
  for i := 1 to Length(s) do
  begin
    Result[2 * i - 1] := IntToHex(Ord(s[i]), 2)[1];
    Result[2 * i] := IntToHex(Ord(s[i]), 2)[2];
  end;
  if Result = '' then
    Result := '-';  // an empty field would vanish between spaces
end;

function Num(v: Double): string;
begin
  Result := FloatToStrF(v, ffExponent, 17, 0);
end;

procedure Fail(const msg: string);
begin
  raise Exception.Create(msg);
end;

function Robot(const fn: string; R: LongInt): LongInt;
begin
  if (R < 0) or (R >= robotCount) then
    Fail(Format('%s: no robot %d (the scene has %d)', [fn, R, robotCount]));
  Result := R;
end;

function Axis(const fn: string; R, i: LongInt): LongInt;
begin
  Robot(fn, R);
  if (i < 0) or (i >= robots[R].axisCount) then
    Fail(Format('%s: robot %d has no axis %d (it has %d)', [fn, R, i, robots[R].axisCount]));
  Result := i;
end;

{ --- robots ------------------------------------------------------------------------------------ }

function GetRobotIndex(ID: string): LongInt;
var
  r: LongInt;
begin
  Result := -1;
  for r := 0 to robotCount - 1 do
    if SameText(robots[r].name, ID) then
      Exit(r);
end;

function GetRobotPos2D(R: LongInt): TState2D;
begin
  Result := robots[Robot('GetRobotPos2D', R)].pose;
end;

function GetRobotX(R: LongInt): Double;
begin
  Result := robots[Robot('GetRobotX', R)].pose.x;
end;

function GetRobotY(R: LongInt): Double;
begin
  Result := robots[Robot('GetRobotY', R)].pose.y;
end;

function GetRobotTheta(R: LongInt): Double;
begin
  Result := robots[Robot('GetRobotTheta', R)].pose.angle;
end;

function GetRobotVel2D(R: LongInt): TState2D;
begin
  Result := robots[Robot('GetRobotVel2D', R)].vel;
end;

function GetRobotVx(R: LongInt): Double;
begin
  Result := robots[Robot('GetRobotVx', R)].vel.x;
end;

function GetRobotVy(R: LongInt): Double;
begin
  Result := robots[Robot('GetRobotVy', R)].vel.y;
end;

function GetRobotW(R: LongInt): Double;
begin
  Result := robots[Robot('GetRobotW', R)].vel.angle;
end;

procedure SetRobotPos(R: LongInt; x: Double; y: Double; z: Double; teta: Double);
begin
  Robot('SetRobotPos', R);
  // The sim moves the robot before the next physics step; GetRobotPos2D keeps this call's pose.
  reply.Add(Format('setpos %d %s %s %s %s', [R, Num(x), Num(y), Num(z), Num(teta)]));
end;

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

{ --- axes -------------------------------------------------------------------------------------- }

function GetAxisIndex(R: LongInt; ID: string; i: LongInt): LongInt;
var
  a: LongInt;
begin
  Result := -1;
  Robot('GetAxisIndex', R);
  for a := 0 to robots[R].axisCount - 1 do
    if SameText(robots[R].axes[a].name, ID) and (robots[R].axes[a].part = i) then
      Exit(a);
end;

procedure SetAxisVoltageRef(R: LongInt; i: LongInt; aVoltage: Double);
begin
  with robots[R].axes[Axis('SetAxisVoltageRef', R, i)] do
  begin
    voltsRef := aVoltage;
    voltsSet := True;
  end;
end;

procedure SetAxisTorqueRef(R: LongInt; i: LongInt; aTorque: Double);
begin
  with robots[R].axes[Axis('SetAxisTorqueRef', R, i)] do
  begin
    torqueRef := aTorque;
    torqueSet := True;
  end;
end;

function GetAxisOdo(R: LongInt; i: LongInt): LongInt;
begin
  Result := robots[R].axes[Axis('GetAxisOdo', R, i)].odo;
end;

function GetAxisPos(R: LongInt; i: LongInt): Double;
begin
  Result := robots[R].axes[Axis('GetAxisPos', R, i)].pos;
end;

function GetAxisSpeed(R: LongInt; i: LongInt): Double;
begin
  Result := robots[R].axes[Axis('GetAxisSpeed', R, i)].speed;
end;

function GetAxisPosDeg(R: LongInt; i: LongInt): Double;
begin
  Result := RadToDeg(robots[R].axes[Axis('GetAxisPosDeg', R, i)].pos);
end;

function GetAxisSpeedDeg(R: LongInt; i: LongInt): Double;
begin
  Result := RadToDeg(robots[R].axes[Axis('GetAxisSpeedDeg', R, i)].speed);
end;

function GetAxisI(R: LongInt; i: LongInt): Double;
begin
  Result := robots[R].axes[Axis('GetAxisI', R, i)].current;
end;

function GetAxisU(R: LongInt; i: LongInt): Double;
begin
  Result := robots[R].axes[Axis('GetAxisU', R, i)].volts;
end;

{ --- utilities --------------------------------------------------------------------------------- }

function ScriptPeriod: Double;
begin
  Result := period;
end;

procedure WriteLn(S: string);
begin
  reply.Add('log ' + Hex(S));
end;

function KeyPressed(k: LongInt): Boolean;
begin
  Result := False;  // no keyboard in a headless run
end;

function GetTickCount: LongWord;
begin
  // Simulated milliseconds, so that runs repeat; SimTwo gives the wall clock's.
  Result := Round(calls * period * 1000);
end;

function NormalizeAngle(ang: Double): Double;
const
  PiD: Double = 3.141592653589793;  // Pi in Double: FPC's Pi is Extended
begin
  Result := ang;
  while Result > PiD do
    Result := Result - 2 * PiD;
  while Result <= -PiD do
    Result := Result + 2 * PiD;
end;

function DiffAngle(a1: Double; a2: Double): Double;
begin
  Result := NormalizeAngle(a1 - a2);
end;

function ATan2(y: Double; x: Double): Double;
begin
  Result := ArcTan2(y, x);
end;

function Sat(a: Double; limit: Double): Double;
begin
  if a > limit then
    Result := limit
  else if a < -limit then
    Result := -limit
  else
    Result := a;
end;

function Dist(x: Double; y: Double): Double;
begin
  Result := Sqrt(x * x + y * y);
end;

function Sign(a: Double): Double;
begin
  if a > 0 then
    Result := 1
  else if a < 0 then
    Result := -1
  else
    Result := 0;
end;

function Deg(angle: Double): Double;
begin
  Result := RadToDeg(angle);
end;

function Rad(angle: Double): Double;
begin
  Result := DegToRad(angle);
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
    if owed[0] > 0 then
      reply.Add(Format('missing %d', [owed[0]]));
  end;
end;

{ --- the lock-step loop ------------------------------------------------------------------------ }

function Words(const line: string): TStringList;
begin
  Result := TStringList.Create;
  Result.Delimiter := ' ';
  Result.StrictDelimiter := True;
  Result.DelimitedText := line;
end;

function NumAt(w: TStringList; i: LongInt): Double;
begin
  Result := StrToFloat(w[i]);
end;

function IntAt(w: TStringList; idx: LongInt): LongInt;
begin
  Result := StrToInt(w[idx]);
end;

procedure Send(const line: string);
begin
  System.WriteLn(Output, line);
end;

{ The set-up block: period, robots, axes, constants, socket; ends with "go". }
procedure ReadSetup;
var
  line: string;
  w: TStringList;
  r: LongInt;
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
        period := NumAt(w, 1)
      else if w[0] = 'dt' then
        physicsDt := NumAt(w, 1)
      else if w[0] = 'seed' then
        RandSeed := IntAt(w, 1)
      else if w[0] = 'udp' then
      begin
        udpAddress := w[1];
        udpPort := IntAt(w, 2);
        udpWaitMs := IntAt(w, 3);
      end
      else if w[0] = 'robot' then
      begin
        if robotCount = MaxRobots then
          Fail('too many robots');
        robots[robotCount].name := w[1];
        robots[robotCount].axisCount := 0;
        Inc(robotCount);
      end
      else if w[0] = 'axis' then
      begin
        r := IntAt(w, 1);
        with robots[r] do
        begin
          if axisCount = MaxAxes then
            Fail('too many axes');
          axes[axisCount].name := w[2];
          axes[axisCount].part := IntAt(w, 3);
          Inc(axisCount);
        end;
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

{ One "step" block: the state before this Control call; ends with "go". }
procedure ReadState;
var
  line: string;
  w: TStringList;
  r, a: LongInt;
begin
  while not EOF(Input) do
  begin
    System.ReadLn(Input, line);
    w := Words(line);
    try
      if w.Count = 0 then
        Continue;
      if w[0] = 'go' then
        Exit
      else if w[0] = 'pose' then
        with robots[IntAt(w, 1)].pose do
        begin
          x := NumAt(w, 2);
          y := NumAt(w, 3);
          angle := NumAt(w, 4);
        end
      else if w[0] = 'vel' then
        with robots[IntAt(w, 1)].vel do
        begin
          x := NumAt(w, 2);
          y := NumAt(w, 3);
          angle := NumAt(w, 4);
        end
      else if w[0] = 'axis' then
      begin
        r := IntAt(w, 1);
        a := IntAt(w, 2);
        with robots[r].axes[a] do
        begin
          pos := NumAt(w, 3);
          speed := NumAt(w, 4);
          odo := IntAt(w, 5);
          current := NumAt(w, 6);
          volts := NumAt(w, 7);
        end;
      end
      else
        Fail('step: unknown line "' + line + '"');
    finally
      w.Free;
    end;
  end;
end;

procedure ClearReferences;
var
  r, a: LongInt;
begin
  for r := 0 to robotCount - 1 do
    for a := 0 to robots[r].axisCount - 1 do
      with robots[r].axes[a] do
      begin
        voltsRef := 0;
        torqueRef := 0;
        voltsSet := False;
        torqueSet := False;
      end;
end;

procedure SendReferences;
var
  r, a: LongInt;
begin
  for r := 0 to robotCount - 1 do
    for a := 0 to robots[r].axisCount - 1 do
      with robots[r].axes[a] do
      begin
        if voltsSet then
          Send(Format('volts %d %d %s', [r, a, Num(voltsRef)]));
        if torqueSet then
          Send(Format('torque %d %d %s', [r, a, Num(torqueRef)]));
      end;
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
    begin
      Send('fatal ' + Hex(E.Message));
      Flush(Output);
      Halt(1);
    end;
  end;
  stopped := False;
  sentLastCall := 0;
  while not EOF(Input) do
  begin
    System.ReadLn(Input, line);
    if line = 'quit' then
      Break;
    if line <> 'step' then
    begin
      Send('fatal ' + Hex('expected "step", got "' + line + '"'));
      Flush(Output);
      Halt(1);
    end;
    reply.Clear;
    ClearReferences;
    sentThisCall := 0;
    try
      ReadState;
      ReceiveBeforeCall;
    except
      on E: Exception do
      begin
        // the link's fault, not the script's
        Send('fatal ' + Hex('step: ' + E.Message));
        Flush(Output);
        Halt(1);
      end;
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
    if not stopped then
      SendReferences;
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
