// simtwo-bridge: a tour of the RobotAtFactory 4.0 field (the incoming warehouse, machine A,
// machine B, the outgoing warehouse) for the AGV, robot 0, localized by the CNN pose
// estimator of `simtwo-bridge serve` over UDP. Copy it into the scene folder as control.pas
// (README, "Use with SimTwo"). The waypoints are those of routes/tour.toml.
//
// Every Control call (every script period, 40 ms):
//  1. the newest reply of the bridge, if it answers the query of the last call, gives the
//     filtered pose of that call (odometry fused with the CNN's estimate, done by the bridge);
//  2. the encoder counts of the last period move that pose to now (dead reckoning);
//  3. a new query goes out with the counts and, in co-simulation, the true pose for the
//     bridge to render; with the scene constant BridgeCameraStream = 1 it carries no pose and
//     the bridge uses SimTwo's camera stream (Cameras window, ZMQ, Send ticked);
//  4. the wheel voltages steer to the next waypoint.
// A missing, late or invalid reply leaves the robot on odometry: nothing here waits.
//
// Scene constants read (add them to <defines> to change them): BridgePort (9810),
// BridgeCameraStream (0).

const
  AGV = 0;
  LeftAxis = 0;
  RightAxis = 1;
  BridgeIP = '127.0.0.1';

  // The AGV's geometry and motors (agv.xml): odometry and the voltage feed-forward.
  WheelRadius = 0.0325;  // m
  Track = 0.135;  // m, between the wheels
  EncoderPPR = 360;  // counts per wheel turn
  MotorRi = 6.1;  // ohm
  MotorKi = 0.2585;  // V s/rad, N m/A
  GearRatio = 1;
  FrictionBv = 0.0012;  // N m s/rad
  FrictionFc = 0.0169;  // N m

  // The go-to-point law.
  MaxSpeed = 0.25;  // m/s
  MaxTurn = 2.5;  // rad/s
  KDistance = 2.0;  // 1/s: speed per metre to go
  KHeading = 4.0;  // 1/s: turn rate per radian of heading error
  TurnInPlace = 0.698131700797732;  // rad (40 deg): turn on the spot beyond this error
  HeadingTolerance = 0.0872664625997165;  // rad (5 deg)
  Tolerance = 0.03;  // m: how near a waypoint counts as there

  // Where the AGV starts (scene.xml), for when the bridge never answers.
  StartX = -0.726;
  StartY = -0.40;
  StartTheta = 1.5707963267949;
  FixTimeout = 1.0;  // s to wait for the bridge's first pose before driving on odometry
  LostAfter = 1.0;  // s without a reply before saying so

var
  WpX, WpY, WpTheta, WpStop: array[0..15] of Double;
  WpHasTheta: array[0..15] of Boolean;
  WpCount, WpIndex: Integer;
  Waiting: Double;  // s left of a stop; -1 for "reached, no stop"
  X, Y, Th: Double;  // the pose steered by: m, m, rad
  HaveFix, Heard, Lost, Done: Boolean;  // Heard: some reply to the last query came
  Seq: Integer;  // the seq of the last query sent
  T, LastReplyT: Double;  // s since the start
  BridgePort: Integer;
  CameraStream: Boolean;
  Reply: TStringList;

procedure AddWaypoint(px, py: Double; hasTheta: Boolean; thetaDeg, stopS: Double);
begin
  WpX[WpCount] := px;
  WpY[WpCount] := py;
  WpHasTheta[WpCount] := hasTheta;
  WpTheta[WpCount] := Rad(thetaDeg);
  WpStop[WpCount] := stopS;
  WpCount := WpCount + 1;
end;

procedure Initialize;
begin
  WpCount := 0;
  AddWaypoint(-0.72, 0.20, False, 0, 0);  // up the west side
  AddWaypoint(-0.545, 0.36, True, 90, 1.0);  // the incoming warehouse's second cell
  AddWaypoint(-0.60, -0.15, True, 0, 1.0);  // west of machine A, facing it
  AddWaypoint(-0.60, -0.40, False, 0, 0);  // round machine A by the south
  AddWaypoint(-0.15, -0.40, False, 0, 0);
  AddWaypoint(0.10, 0.15, True, 0, 1.0);  // west of machine B, facing it
  AddWaypoint(0.0, -0.30, False, 0, 0);
  AddWaypoint(0.545, -0.36, True, -90, 1.0);  // the outgoing warehouse's second cell
  WpIndex := 0;
  Waiting := 0;
  HaveFix := False;
  Heard := False;
  Lost := False;
  Done := False;
  Seq := -1;
  T := 0;
  LastReplyT := 0;
  BridgePort := Round(GetSceneConstant('BridgePort', 9810));
  CameraStream := GetSceneConstant('BridgeCameraStream', 0) <> 0;
  Reply := TStringList.Create;
  WriteLn(Format('route: %d waypoints; bridge at %s:%d', [WpCount, BridgeIP, BridgePort]));
end;

// A field of the reply in Reply (name line, value line), or def when absent or not a number.
function Field(name: string; def: Double): Double;
var
  i: Integer;
begin
  Result := def;
  i := Reply.IndexOf(name);
  if (i >= 0) and (i + 1 < Reply.Count) then
  begin
    try
      Result := StrToFloat(Reply.Strings[i + 1]);
    except
      Result := def;
    end;
  end;
end;

// Reads every waiting reply; true when one answers the last query (seq) with a pose, which
// then is in X, Y, Th. Older replies are late: the pose they give is already stale.
function ReadBridge: Boolean;
var
  s, answer: string;
begin
  Result := False;
  answer := '';
  while GetUDPPacketCount() > 0 do
  begin
    s := ReadUDPPacket();
    Reply.Text := s;
    if Round(Field('seq', -1)) = Seq then
      answer := s;
  end;
  s := ReadUDPData();  // the byte stream holds the same datagrams: empty it
  if answer = '' then
    Exit;
  Heard := True;
  Reply.Text := answer;
  if Reply.IndexOf('fx') >= 0 then
  begin
    X := Field('fx', X);
    Y := Field('fy', Y);
    Th := Field('ftheta', Th);
    Result := True;
  end
  else if Field('valid', 0) = 1 then
  begin
    X := Field('x', X);
    Y := Field('y', Y);
    Th := Field('theta', Th);
    Result := True;
  end;
end;

// Dead reckoning: the pose moved by one period's encoder counts of the left and right wheel.
procedure MoveByCounts(left, right: Integer);
var
  dl, dr, ds, dth: Double;
begin
  dl := 2 * Pi * WheelRadius * left / EncoderPPR;
  dr := 2 * Pi * WheelRadius * right / EncoderPPR;
  ds := (dl + dr) / 2;
  dth := (dr - dl) / Track;
  X := X + ds * Cos(Th + dth / 2);
  Y := Y + ds * Sin(Th + dth / 2);
  Th := NormalizeAngle(Th + dth);
end;

procedure AddValue(list: TStringList; name, value: string);
begin
  list.Add(name);
  list.Add(value);
  list.Add('');
end;

procedure SendQuery(left, right: Integer);
var
  q: TStringList;
  p: TState2D;
begin
  Seq := Seq + 1;
  q := TStringList.Create;
  AddValue(q, 'seq', IntToStr(Seq));
  if not CameraStream then
  begin
    p := GetRobotPos2D(AGV);  // co-simulation: the bridge renders the camera at this pose
    AddValue(q, 'x', Format('%.6g', [p.x]));
    AddValue(q, 'y', Format('%.6g', [p.y]));
    AddValue(q, 'theta', Format('%.6g', [p.angle]));
  end;
  AddValue(q, 'odo_left', IntToStr(left));
  AddValue(q, 'odo_right', IntToStr(right));
  WriteUDPData(BridgeIP, BridgePort, q.Text);
  q.Free;
end;

// The voltage that holds a wheel at w rad/s against the motor's friction.
function VoltsFor(w: Double): Double;
begin
  Result := 0;
  if w <> 0 then
    Result := (FrictionBv * w + FrictionFc * Sign(w)) * MotorRi / (MotorKi * GearRatio)
      + w * MotorKi / GearRatio;
end;

procedure SetWheels(v, w: Double);
begin
  SetAxisVoltageRef(AGV, LeftAxis, VoltsFor((v - w * Track / 2) / WheelRadius));
  SetAxisVoltageRef(AGV, RightAxis, VoltsFor((v + w * Track / 2) / WheelRadius));
end;

// The go-to-point law: drive to waypoint WpIndex, turn to its heading, wait its stop.
procedure Steer;
var
  dx, dy, d, err, sp, v, w: Double;
begin
  v := 0;
  w := 0;
  dx := WpX[WpIndex] - X;
  dy := WpY[WpIndex] - Y;
  d := Sqrt(dx * dx + dy * dy);
  if (d > Tolerance) and (Waiting = 0) then
  begin
    err := NormalizeAngle(ATan2(dy, dx) - Th);
    w := Sat(KHeading * err, MaxTurn);
    if Abs(err) <= TurnInPlace then
    begin
      sp := KDistance * d;
      if sp > MaxSpeed then
        sp := MaxSpeed;
      v := sp * Cos(err);
    end;
    SetWheels(v, w);
    Exit;
  end;
  if WpHasTheta[WpIndex] and (Waiting = 0) then
  begin
    err := NormalizeAngle(WpTheta[WpIndex] - Th);
    if Abs(err) > HeadingTolerance then
    begin
      SetWheels(0, Sat(KHeading * err, MaxTurn));
      Exit;
    end;
  end;
  if Waiting = 0 then
  begin
    WriteLn(Format('waypoint %d of %d at %.2f s', [WpIndex + 1, WpCount, T]));
    if WpStop[WpIndex] > 0 then
      Waiting := WpStop[WpIndex]
    else
      Waiting := -1;
  end;
  if Waiting > 0 then
  begin
    Waiting := Waiting - ScriptPeriod();
    if Waiting < 1e-9 then
      Waiting := 0;
    if Waiting > 0 then
      Exit;
  end;
  Waiting := 0;
  WpIndex := WpIndex + 1;
  if WpIndex >= WpCount then
  begin
    Done := True;
    WriteLn(Format('route done at %.2f s', [T]));
  end;
end;

procedure Control;
var
  left, right: Integer;
  fresh: Boolean;
begin
  left := GetAxisOdo(AGV, LeftAxis);
  right := GetAxisOdo(AGV, RightAxis);
  fresh := ReadBridge();
  if fresh then
  begin
    LastReplyT := T;
    if not HaveFix then
      WriteLn(Format('first fix at %.2f s: (%.3f, %.3f) m, %.1f deg', [T, X, Y, Deg(Th)]));
    HaveFix := True;
    if Lost then
      WriteLn(Format('poses from the bridge again at %.2f s', [T]));
    Lost := False;
  end
  else if HaveFix and (not Lost) and (T - LastReplyT > LostAfter) then
  begin
    WriteLn(Format('no pose from the bridge since %.2f s: driving on odometry', [LastReplyT]));
    Lost := True;
  end;
  if (not HaveFix) and (T >= FixTimeout) then
  begin
    if Heard then
      WriteLn(Format('the bridge sees no marker from here after %.1f s: driving on odometry ' +
        'from the start pose', [FixTimeout]))
    else
      WriteLn(Format('no reply from the bridge at %s:%d after %.1f s: driving on odometry ' +
        'from the start pose', [BridgeIP, BridgePort, FixTimeout]));
    X := StartX;
    Y := StartY;
    Th := StartTheta;
    HaveFix := True;
    Lost := not Heard;
    LastReplyT := T;
  end;
  if HaveFix then
    MoveByCounts(left, right);  // the pose of the last call (or the reply's) moved to now
  SendQuery(left, right);
  if HaveFix and (not Done) then
    Steer();
  T := T + ScriptPeriod();
end;
