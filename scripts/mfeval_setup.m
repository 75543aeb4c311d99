function shim = mfeval_setup(mfeval_dir)
% MFEVAL_SETUP  Put MFeval (the folder holding its "+mfeval" package) on the Octave path.
%
%   SHIM = mfeval_setup(MFEVAL_DIR) returns the temporary folder holding two shims, put ahead of MFeval
%   on the path (remove it with rmpath(SHIM); rmdir(SHIM, 's') when done). Octave lacks two things
%   MFeval uses: coder.extrinsic (a MATLAB code-generation directive, a no-op here) and contains() for
%   char arguments (readTIR uses it to test for CR characters). No MFeval file is changed.

  shim = tempname();
  mkdir(shim);
  mkdir(fullfile(shim, '+coder'));
  fid = fopen(fullfile(shim, '+coder', 'extrinsic.m'), 'w');
  fprintf(fid, 'function extrinsic(varargin)\nend\n');
  fclose(fid);
  if ~exist('contains')
    fid = fopen(fullfile(shim, 'contains.m'), 'w');
    fprintf(fid, 'function tf = contains(str, pattern)\n  tf = ~isempty(strfind(str, pattern));\nend\n');
    fclose(fid);
  end
  addpath(mfeval_dir);
  addpath(shim);  % added last, so searched first
  warning('off', 'all');
end
