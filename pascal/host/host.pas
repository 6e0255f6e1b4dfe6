{ The headless host of a SimTwo script: SimTwo's hidden header, the script (copied beside this
  file as control.pas by the build), and a main block that hands Initialize and Control to the
  lock-step loop instead of SimTwo's "call Control" (simtwo-spec.md §4.5). The build defines
  SCRIPT_HAS_INITIALIZE when the script declares Initialize (System has an intrinsic of that
  name, so "declared(Initialize)" cannot tell). }
program simtwo_script_host;

{$mode delphi}{$H+}

uses
  // later units shadow earlier ones: SimTwo's Sign, not Math's
  SysUtils, Classes, Math, Variants, simtwomatrix, simtwoutils, simtwonet, simtwogui, simtwohost;

const
  MaxDim = 8;
  k = MaxDim - 1;

{$I control.pas}

begin
{$ifdef SCRIPT_HAS_INITIALIZE}
  HostRun(Initialize, Control);
{$else}
  HostRun(nil, Control);
{$endif}
end.
