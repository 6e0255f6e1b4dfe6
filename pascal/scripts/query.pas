// simtwo-bridge: check the set-up. Every Control call asks the bridge (`simtwo-bridge serve`)
// where robot 0 is; once a second it prints the newest estimate next to the true pose.
// Copy it into the scene folder as control.pas (README, "Use with SimTwo"); the robot does
// not move.
//
// Scene constants read (add them to <defines> to change them): BridgePort (9810),
// BridgeCameraStream (0; 1: send no pose, the bridge uses SimTwo's camera stream).

const
  Robot0 = 0;
  BridgeIP = '127.0.0.1';
  PrintEvery = 25;  // Control calls: 1 s at the default 40 ms script period

var
  Seq, Calls, Answered: Integer;
  BridgePort: Integer;
  CameraStream: Boolean;
  Reply: TStringList;
  Newest: string;  // the newest reply, '' before the first
  Dropped: string;

procedure Initialize;
begin
  Seq := -1;
  Calls := 0;
  Answered := 0;
  Newest := '';
  BridgePort := Round(GetSceneConstant('BridgePort', 9810));
  CameraStream := GetSceneConstant('BridgeCameraStream', 0) <> 0;
  Reply := TStringList.Create;
  WriteLn(Format('asking the bridge at %s:%d every %.0f ms', [BridgeIP, BridgePort,
    1000 * ScriptPeriod()]));
end;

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

procedure AddValue(list: TStringList; name, value: string);
begin
  list.Add(name);
  list.Add(value);
  list.Add('');
end;

procedure Report;
var
  p: TState2D;
  ex, ey, eth, errMm, errDeg: Double;
  i: Integer;
begin
  p := GetRobotPos2D(Robot0);
  if Newest = '' then
  begin
    WriteLn(Format('true (%.3f, %.3f) m, %.1f deg; no reply from the bridge at %s:%d yet: is ' +
      'simtwo-bridge serve running, and UDP Connect ticked (Config, I/O)?', [p.x, p.y,
      Deg(p.angle), BridgeIP, BridgePort]));
    Exit;
  end;
  Reply.Text := Newest;
  i := Reply.IndexOf('error');
  if (i >= 0) and (i + 1 < Reply.Count) then
  begin
    WriteLn('the bridge says: ' + Reply.Strings[i + 1]);
    Exit;
  end;
  ex := Field('x', 0);
  ey := Field('y', 0);
  eth := Field('theta', 0);
  errMm := 1000 * Dist(ex - p.x, ey - p.y);
  errDeg := Abs(Deg(DiffAngle(eth, p.angle)));
  WriteLn(Format('true (%.3f, %.3f) m, %.1f deg; estimate (%.3f, %.3f) m, %.1f deg; error %.1f ' +
    'mm, %.2f deg; markers %d; %.0f ms; %d of %d answered', [p.x, p.y, Deg(p.angle), ex, ey,
    Deg(eth), errMm, errDeg, Round(Field('markers', 0)), Field('ms', 0), Answered, Seq + 1]));
  if Field('valid', 0) = 0 then
    WriteLn('  (no marker in view: that estimate is a guess)');
end;

procedure Control;
var
  q: TStringList;
  p: TState2D;
begin
  // The replies that came since the last call, oldest first: keep the newest.
  while GetUDPPacketCount() > 0 do
  begin
    Newest := ReadUDPPacket();
    Answered := Answered + 1;
  end;
  Dropped := ReadUDPData();  // the byte stream holds the same datagrams: empty it
  if Calls mod PrintEvery = PrintEvery - 1 then
    Report();
  Seq := Seq + 1;
  q := TStringList.Create;
  AddValue(q, 'seq', IntToStr(Seq));
  if not CameraStream then
  begin
    p := GetRobotPos2D(Robot0);
    AddValue(q, 'x', Format('%.6g', [p.x]));
    AddValue(q, 'y', Format('%.6g', [p.y]));
    AddValue(q, 'theta', Format('%.6g', [p.angle]));
  end;
  WriteUDPData(BridgeIP, BridgePort, q.Text);
  q.Free;
  Calls := Calls + 1;
end;
