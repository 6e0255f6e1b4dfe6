{ The headless host of a SimTwo script: SimTwo's hidden header, the script (copied beside this
  file as control.pas by the build), and a main block that hands Initialize and Control to the
  lock-step loop instead of SimTwo's "call Control" (simtwo-spec.md §4.5). }
program simtwo_script_host;

{$mode delphi}{$H+}

uses
  SysUtils, Classes, Math, simtwohost;

const
  MaxDim = 8;
  k = MaxDim - 1;

{$I control.pas}

begin
{$if declared(Initialize)}
  HostRun(Initialize, Control);
{$else}
  HostRun(nil, Control);
{$endif}
end.
